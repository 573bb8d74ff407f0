"""A recording that scales, read back from the file: sorted on the candidate timeline, the same
content for the same run whatever order the workers finish in, what does not change logged once,
and a bounded size per candidate."""

import copy
import random

import pytest
from rerun.chunk import RrdReader

from layout_opt.recording import Recorder
from layout_opt.run import best_candidate
from layout_opt.run_dir import open_run
from tests.layout_opt.conftest import SMALL_EXPERIMENT, optimised_run, write_experiment
from tests.layout_opt.test_recording import rerun_home  # noqa: F401 - rerun's files out of the user's folders

MAX_BYTES_PER_CANDIDATE = 20_000  # on this coarse scene (1,452 grid points); the old recording took about 33 kB


@pytest.fixture(scope="module")
def twin_runs(tmp_path_factory):
    """The same search twice on a pool of two workers (candidates may finish out of order)."""
    folder = tmp_path_factory.mktemp("twins")
    experiment = write_experiment(folder, copy.deepcopy(SMALL_EXPERIMENT))
    return experiment, [optimised_run(experiment, folder / name, "--workers", "2") for name in ("run_a", "run_b")]


def content(path) -> list[tuple[str, dict]]:
    """Per chunk in file order: its entity and its columns (candidate times and component values);
    the row ids, the start time and the recording's name (its run folder's) left out."""
    chunks = []
    for chunk in RrdReader(str(path)).stream().to_chunks():
        batch = chunk.to_record_batch()
        columns = {n: batch.column(n).to_pylist() for n in batch.schema.names
                   if (":" in n or n == "candidate") and not n.startswith("RecordingInfo:")}
        chunks.append((chunk.entity_path, columns))
    return chunks


def test_every_entity_is_sorted_on_the_candidate_timeline(twin_runs):
    times = {}
    for entity, columns in content(twin_runs[1][0] / "recording.rrd"):
        times.setdefault(entity, []).extend(columns.get("candidate", []))
    candidates = open_run(twin_runs[1][0]).candidates
    assert set(times["/candidate"]) == {c.id for c in candidates} | {len(candidates)}
    unsorted = [entity for entity, logged in times.items() if logged != sorted(logged)]
    assert not unsorted


def test_the_same_run_gives_the_same_content(twin_runs):
    first, second = (content(run / "recording.rrd") for run in twin_runs[1])
    assert len(first) == len(second) and first == second


def test_what_does_not_change_is_logged_once_and_the_size_is_bounded(twin_runs, tmp_path):
    """The pulleys do not move: the force map, the fixed table's map and the pulleys once; the
    moving block's map at (nearly) every candidate. Bytes per candidate beyond the static parts."""
    experiment, runs = twin_runs
    times = {}
    for entity, columns in content(runs[0] / "recording.rrd"):
        times.setdefault(entity, []).extend(columns.get("candidate", []))
    evaluated = [c for c in open_run(runs[0]).candidates if c.evaluated]
    assert times["/lab/maps/force"] == times["/lab/maps/collision/table"] == times["/lab/pulleys"] == [0]
    assert len(times["/lab/maps/collision/block"]) >= len(evaluated) - 1
    view = open_run(runs[0])
    static = tmp_path / "static.rrd"
    with Recorder(static, view.scene, view.space, view.experiment, name=runs[0].name):
        pass
    per_candidate = ((runs[0] / "recording.rrd").stat().st_size - static.stat().st_size) / len(evaluated)
    assert 0 < per_candidate <= MAX_BYTES_PER_CANDIDATE


def test_any_finishing_order_within_a_generation_gives_the_same_recording(twin_runs, tmp_path):
    """Workers finish a generation's candidates in any order; the recorder writes them in id order."""
    view = open_run(twin_runs[1][0])
    candidates = view.candidates
    best = best_candidate(candidates)
    shuffled = sorted(candidates, key=lambda c: (c.generation, random.Random(c.id).random()))
    assert [c.id for c in shuffled] != [c.id for c in candidates]
    paths = []
    for name, order in (("in_order", candidates), ("shuffled", shuffled)):
        paths.append(tmp_path / f"{name}.rrd")
        with Recorder(paths[-1], view.scene, view.space, view.experiment, name="same") as recorder:
            for candidate in order:
                recorder.on_finish(candidate, best)
    assert content(paths[0]) == content(paths[1])
