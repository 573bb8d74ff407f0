"""Shared fixtures."""

from pathlib import Path

import pytest

from tests.helpers import write_meshes, write_scene


@pytest.fixture
def scene_file(tmp_path) -> Path:
    return write_scene(tmp_path)


@pytest.fixture(scope="module")
def module_scene_file(tmp_path_factory) -> Path:
    return write_scene(tmp_path_factory.mktemp("scene"))


@pytest.fixture(scope="session")
def mesh_files(tmp_path_factory) -> dict[str, Path]:
    """The STL files of `tests.helpers.write_meshes`, written once."""
    return write_meshes(tmp_path_factory.mktemp("meshes"))
