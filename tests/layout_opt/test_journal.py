"""The journal writes and reads Optuna's tables itself, a table at a time: Optuna reads back the
trial its own `create_trial` makes of the same candidate (the reference), and the journal reads
back the candidate it wrote. A sole writer's SQLite journal is in write-ahead-log mode while it is open
and a single file once closed."""

import sqlite3

import optuna
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from optuna.distributions import FloatDistribution
from optuna.trial import TrialState, create_trial

from layout_opt.journal import STUDY_NAME, VOLUME_KEYS, Candidate, Journal

AXES = ["sat.x", "sat.yaw"]
META = {"axes": AXES, "experiment_sha256": "test"}
values = st.floats(-10, 10, allow_nan=False, width=32)
volumes = st.fixed_dictionaries({key: st.floats(0, 100, allow_nan=False) for key in VOLUME_KEYS})
outcomes = st.one_of(  # what becomes of a proposal: rejected at once, evaluated, or still owed
    st.tuples(st.just("rejected:clearance"), st.floats(0, 2), st.just({})),
    st.tuples(st.sampled_from(["ok", "infeasible:force"]), st.floats(0, 2), volumes),
    st.none(),
)
generations = st.lists(st.tuples(st.lists(values, min_size=2, max_size=2), st.floats(0, 5), outcomes), min_size=1, max_size=4)


def _reference_trial(candidate: Candidate):
    """The trial Optuna's own API makes of a finished or pending candidate (as `study.add_trial` would store it)."""
    params = dict(zip(AXES, candidate.values))
    attrs = {"generation": candidate.generation, "relocation_m": candidate.relocation_m}
    state, value = TrialState.WAITING, None
    if candidate.finished:
        attrs |= {"status": candidate.status, "violation": candidate.violation} | candidate.volumes
        if candidate.duration_s is not None:
            attrs["duration_s"] = candidate.duration_s
        evaluated = not candidate.status.startswith("rejected")
        state, value = (TrialState.COMPLETE, candidate.volumes["feasible_m3"]) if evaluated else (TrialState.FAIL, None)
    return create_trial(state=state, value=value, params=params, user_attrs=attrs,
                        distributions={name: FloatDistribution(v - 1.0, v + 1.0) for name, v in params.items()})


def _as_optuna_reads(trial):
    return (trial.state, trial.values, trial.params, trial.distributions, trial.user_attrs)


@pytest.fixture(scope="module")
def journals(tmp_path_factory):
    """(a sole writer's journal, Optuna's storage of it, a reader's journal), shared by the examples."""
    url = f"sqlite:///{tmp_path_factory.mktemp('journal') / 'study.db'}"
    writer = Journal(url, META, sole_writer=True)
    return writer, optuna.storages.RDBStorage(url), Journal(url, META, read_only=True)


@settings(max_examples=12, deadline=None)
@given(batches=st.lists(generations, min_size=1, max_size=3))
def test_the_journal_writes_what_optuna_writes_and_reads_back_what_it_wrote(journals, batches):
    journal, storage, reader = journals
    before = journal.candidates()
    written, generation = [], before[-1].generation + 1 if before else 0
    for batch in batches:
        proposed = [Candidate(len(before) + len(written) + k, generation, [float(v) for v in vector], relocation_m=relocation)
                    for k, (vector, relocation, _) in enumerate(batch)]
        for candidate, (_, _, outcome) in zip(proposed, batch):
            if outcome is not None and outcome[0].startswith("rejected"):
                candidate.status, candidate.violation = outcome[0], outcome[1]
        journal.propose(proposed)
        for candidate, (_, _, outcome) in zip(proposed, batch):
            if outcome is not None and not candidate.finished:
                candidate.status, candidate.violation, candidate.volumes, candidate.duration_s = outcome[0], outcome[1], dict(outcome[2]), 0.5
                assert journal.finish(candidate)
                assert not journal.finish(candidate)  # journaled exactly once
        written += proposed
        generation += 1
    journal.close()  # the next example reopens the log at its first write
    ours = optuna.load_study(study_name=STUDY_NAME, storage=storage).trials[len(before):]
    assert [t.number for t in ours] == [c.id for c in written]
    assert [_as_optuna_reads(t) for t in ours] == [_as_optuna_reads(_reference_trial(c)) for c in written]
    assert all(t.datetime_start is not None and (t.datetime_complete is not None) == t.state.is_finished() for t in ours)
    assert reader.candidates() == before + written
    assert journal.candidates() == before + written  # finished ones from its memory, the rest read again


def test_a_sole_writers_journal_is_one_file_again_once_closed(tmp_path):
    url = f"sqlite:///{tmp_path / 'study.db'}"
    journal = Journal(url, META, sole_writer=True)
    journal.propose([Candidate(0, 0, [1.0, 2.0], relocation_m=0.0)])
    mode = lambda: sqlite3.connect(tmp_path / "study.db").execute("PRAGMA journal_mode").fetchone()[0]  # noqa: E731
    assert mode() == "wal" and (tmp_path / "study.db-wal").exists()
    reader = Journal(url, META, read_only=True)  # a reader meanwhile (export, optuna-dashboard) sees the proposal
    assert [c.values for c in reader.candidates()] == [[1.0, 2.0]]
    reader.storage.engine.dispose()
    journal.close()
    assert mode() == "delete" and sorted(p.name for p in tmp_path.iterdir()) == ["study.db"]
    shared = Journal(url, META)  # a journal other drivers may share stays in rollback mode
    shared.propose([Candidate(1, 1, [3.0, 4.0], relocation_m=0.0)])
    assert mode() == "delete"
