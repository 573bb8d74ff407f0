"""The safe-map audit's own oracle (experiments/audit_reference.py, which reads scene files without
`mss`) agrees with `mss`'s per-point reference, so that the audit's counts mean what they say."""

import importlib.util

import numpy as np
import pytest

from mss.evaluate import check_points
from mss.scene import load_scene
from tests.helpers import BUNDLED_SCENE, REPO


def _module(name: str):
    spec = importlib.util.spec_from_file_location(name, REPO / "experiments" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("kind", ["lab", "mixed", "boundary"])
def test_the_audit_oracle_agrees_with_the_reference(kind, tmp_path):
    oracle, scenes = _module("audit_reference"), _module("audit_scenes")
    path = BUNDLED_SCENE if kind == "lab" else scenes.KINDS[kind](tmp_path, seed=3)
    audit = oracle.load(path)
    rng = np.random.default_rng(7)
    points = audit.box_min + rng.random((100, 3)) * (audit.box_max - audit.box_min)
    near = [o.low + rng.random((15, 3)) * (o.high - o.low) for o in audit.obstacles]  # collisions with every obstacle
    points = np.concatenate([points, *near])
    points = points[((points >= audit.box_min) & (points <= audit.box_max)).all(axis=1)]
    truth = oracle.classify(audit, points)
    reference = check_points(load_scene(path), points, "reference")
    assert 0 < truth["collision_infeasible"].sum() < len(points)
    np.testing.assert_array_equal(truth["collision_infeasible"], ~reference.collision_free)
    np.testing.assert_array_equal(truth["force_infeasible"], ~reference.force_feasible)
    np.testing.assert_array_equal(truth["infeasible"], ~reference.feasible)
    finite = np.isfinite(reference.tension_margin)
    np.testing.assert_allclose(truth["margin"][finite], reference.tension_margin[finite], atol=1e-5)
