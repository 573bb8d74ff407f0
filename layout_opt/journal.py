"""The run journal: an Optuna study (by default RUN_DIR/study.db, `layout_opt.run_dir`), one trial per candidate.

Candidate id = trial number. A generation's proposals are written first, in one transaction
(WAITING, with their design vector; rejected ones straight away as FAIL with their status); an
evaluated candidate is then completed in one transaction (its attributes, value and state, so a
kill leaves it either WAITING, and it is simply re-run, or complete). Replaying the study gives every finished candidate,
and the proposals still owed an evaluation, so a run killed at any moment resumes losing nothing.

The rows are Optuna's own (`optuna.storages._rdb.models`: the tables RDBStorage reads, so Optuna and
optuna-dashboard read the study as any other), written and read a table at a time: Optuna's
per-attribute calls cost about 20 queries per candidate. A journal with one writer (the sole
driver of RUN_DIR/study.db) is kept in SQLite's write-ahead log mode while it runs, one fsync per
commit instead of several, and is a single file again once `close`d.
"""

import dataclasses
import json
import time
import warnings
from datetime import datetime, timezone
from dataclasses import dataclass, field
from urllib.parse import quote

import optuna
import sqlalchemy
from optuna.distributions import FloatDistribution, distribution_to_json
from optuna.storages._rdb import models  # the tables behind RDBStorage, written a table at a time
from optuna.trial import TrialState

from mss import volume_keys

from .errors import RunDirError

STUDY_NAME = "mss-layout"
OPEN_ATTEMPTS = 5
FINISHED = (TrialState.COMPLETE, TrialState.FAIL)
TRIALS, PARAMS, USER_ATTRS, VALUES = (m.__table__ for m in (models.TrialModel, models.TrialParamModel, models.TrialUserAttributeModel, models.TrialValueModel))
VOLUME_KEYS = volume_keys()  # feasible_m3, then each condition's infeasible set
OBJECTIVE_NAME = VOLUME_KEYS[0]  # the trials' value, named so in optuna-dashboard


@dataclass
class Candidate:
    """One proposed layout and, once finished, what came of it."""

    id: int
    generation: int
    values: list[float]  # design vector, axis order of the design space
    status: str = "pending"  # pending, ok, rejected:<constraint>, infeasible:<condition>
    violation: float = 0.0
    volumes: dict = field(default_factory=dict)  # VOLUME_KEYS -> m^3
    duration_s: float | None = None
    relocation_m: float | None = None  # relocation effort against the baseline (`relocation`), known when proposed
    detail: str = ""  # why it is infeasible, in words (e.g. the required path's file and move)
    view: object = field(default=None, repr=False, compare=False)  # `MapView` of its evaluation in this run (never journaled)

    @property
    def finished(self) -> bool:
        return self.status != "pending"

    @property
    def evaluated(self) -> bool:
        """Counts against the budget: the evaluator ran on it."""
        return self.finished and not self.status.startswith("rejected")


JOURNAL_ERRORS = (sqlalchemy.exc.SQLAlchemyError, optuna.exceptions.StorageInternalError)  # a database that fails


def database_problem(error: Exception) -> str:
    """One line on why the database failed (Optuna wraps SQLAlchemy's reason in a generic one)."""
    if isinstance(error, optuna.exceptions.StorageInternalError) and error.__cause__ is not None:
        error = error.__cause__
    if isinstance(error, sqlalchemy.exc.DBAPIError) and error.orig is not None:
        error = error.orig
    return (str(error).splitlines() or [type(error).__name__])[0][:160]


def check_storage_url(url: str) -> None:
    """Refuse a journal URL that cannot be used (malformed, or its database driver is missing)."""
    try:
        sqlalchemy.engine.make_url(url).get_dialect().import_dbapi()
    except sqlalchemy.exc.ArgumentError:
        raise RunDirError(f"--storage {url}: not a database URL; give e.g. sqlite:////path/study.db or postgresql://user@host/db") from None
    except (ImportError, sqlalchemy.exc.NoSuchModuleError) as error:
        raise RunDirError(f"--storage {url}: its database driver is not installed ({error}); install it (for PostgreSQL: pip install 'psycopg[binary]' and a URL postgresql+psycopg://...)") from None


def describe_difference(stored: dict, meta: dict) -> str:
    """Which parts of a run's identity differ, in words (a changed mesh named by its obstacle)."""
    words = []
    for key in sorted(set(stored) | set(meta)):
        if stored.get(key) == meta.get(key):
            continue
        if key == "meshes_sha256" and isinstance(stored.get(key), dict):
            old, new = stored[key], meta.get(key) or {}
            changed = sorted(name for name in set(old) | set(new) if old.get(name) != new.get(name))
            words.append(f"the mesh file of {', '.join(changed)} (its contents)")
        else:
            words.append({"experiment_sha256": "the experiment or its scene file"}.get(key, key))
    return ", ".join(words)


def _refuse_foreign_database(engine, storage_url: str) -> list[str]:
    """A database that holds tables but no Optuna study is someone else's: never add ours to it.
    Returns its tables."""
    tables = sqlalchemy.inspect(engine).get_table_names()
    if tables and "studies" not in tables:
        shown = ", ".join(sorted(tables)[:5]) + (", ..." if len(tables) > 5 else "")
        raise RunDirError(f"{storage_url}: a database of another program (tables: {shown}), not an mss-layout journal; use a new RUN_DIR or --storage")
    return tables


def _refuse_damaged_database(engine, where: str) -> None:
    """SQLite reads only the pages a query needs, so a damaged page can go unnoticed until a write
    lands on it: check every page first (`PRAGMA quick_check`, a fraction of a second for a run)."""
    if engine.dialect.name != "sqlite":
        return
    with engine.connect() as db:
        verdict = [row[0] for row in db.exec_driver_sql("PRAGMA quick_check").fetchall()]
    if verdict != ["ok"]:
        first = " ".join(verdict[0].split())[:160] if verdict else "no answer"
        raise RunDirError(f"{where}: the journal is damaged ({first}); restore it from a copy, or start a new RUN_DIR")


def read_only_url(storage_url: str) -> str:
    """`storage_url` opened read-only where the database allows it (SQLite: mode=ro), so that a
    reader (export) works in a read-only RUN_DIR and can never change the journal."""
    prefix = "sqlite:///"
    if not storage_url.startswith(prefix) or storage_url.startswith(prefix + "file:"):
        return storage_url
    return f"{prefix}file:{quote(storage_url[len(prefix):])}?mode=ro&uri=true"


def stored_meta(storage_url: str, where: str) -> dict:
    """The run's identity as the journal at `storage_url` stores it, read without writing;
    `RunDirError` naming `where` if it is not an mss-layout journal."""
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    try:
        probe = sqlalchemy.create_engine(storage_url)
        try:
            _refuse_damaged_database(probe, where)
        finally:
            probe.dispose()
        study = optuna.load_study(study_name=STUDY_NAME, storage=storage_url)
        meta = study.user_attrs.get("meta")
    except RunDirError:
        raise
    except Exception as error:  # sqlite / sqlalchemy / optuna errors: all mean "not a readable journal"
        raise RunDirError(f"{where}: not a readable run journal ({database_problem(error)})") from None
    if not isinstance(meta, dict):
        raise RunDirError(f"{where}: the journal names no run (no meta); it was not written by mss-layout optimise")
    return meta


class Journal:
    """Reads and appends candidates of one run; `meta` identifies the run's experiment.

    `sole_writer`: no other process writes this database while it is open (RUN_DIR/study.db under
    RUN_DIR's lock), so SQLite may keep it in write-ahead log mode until `close`."""

    def __init__(self, storage_url: str, meta: dict, read_only: bool = False, sole_writer: bool = False):
        optuna.logging.set_verbosity(optuna.logging.WARNING)
        self.storage_url = storage_url
        self._write_ahead = sole_writer and not read_only and storage_url.startswith("sqlite")
        self._in_write_ahead_log = False  # an existing database switches at its first write (a refused resume leaves it as it was)
        self._finished: dict[int, Candidate] = {}  # trial id -> a finished candidate (never changes again)
        for attempt in range(OPEN_ATTEMPTS):
            try:
                stored = self._open(storage_url, read_only)
                break
            except (*JOURNAL_ERRORS, RuntimeError, ValueError, KeyError) as error:
                racing = isinstance(error, sqlalchemy.exc.IntegrityError) or "already exists" in str(error)
                if racing and attempt < OPEN_ATTEMPTS - 1:  # another driver created the schema at the same moment
                    time.sleep(0.2 * (attempt + 1))
                    continue
                problem = database_problem(error)
                if "disk is full" in problem:
                    raise RunDirError(f"{storage_url}: cannot be written ({problem}); free disk space and run the command again") from None
                raise RunDirError(f"{storage_url}: not a readable mss-layout journal ({problem}); use a new RUN_DIR") from None
        if stored is None:
            if read_only:
                raise RunDirError(f"{storage_url}: the journal names no run (no meta); it was not written by mss-layout optimise")
            self.study.set_user_attr("meta", meta)
        elif stored != meta:
            raise RunDirError(f"{storage_url}: the journal belongs to another run (changed: {describe_difference(stored, meta)}); use a new RUN_DIR")
        self.axis_names = meta["axes"]
        self.study_id = self.study._study_id

    def _open(self, storage_url: str, read_only: bool = False):
        """Open (or create, unless `read_only`) the study; return the meta it holds (None if new)."""
        sqlite = storage_url.startswith("sqlite")
        engine = {"connect_args": {"timeout": 60}} if sqlite else {}
        probe = sqlalchemy.create_engine(storage_url, **engine)
        try:
            new = not _refuse_foreign_database(probe, storage_url)
            _refuse_damaged_database(probe, storage_url)
            if self._write_ahead and new:  # before Optuna's CREATEs, each a commit
                _set_journal_mode(probe, "WAL")
                self._in_write_ahead_log = True
        finally:
            probe.dispose()
        # Tables Optuna creates now are of its schema: checking their version would load its migrations again
        self.storage = optuna.storages.RDBStorage(storage_url, engine_kwargs=engine, skip_compatibility_check=new)
        names = optuna.get_all_study_names(self.storage)
        if names and STUDY_NAME not in names:
            raise RunDirError(f"{storage_url}: holds other Optuna studies ({', '.join(names)}), not an mss-layout run; use a new RUN_DIR")
        if read_only:
            self.study = optuna.load_study(storage=self.storage, study_name=STUDY_NAME)
        else:
            self.study = optuna.create_study(storage=self.storage, study_name=STUDY_NAME, direction="maximize", load_if_exists=True)
            if self.study.metric_names is None:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)  # stable since Optuna 3.2
                    self.study.set_metric_names([OBJECTIVE_NAME])
        return self.study.user_attrs.get("meta")

    def _writing(self) -> None:
        """Before a write: a sole writer's SQLite journal goes into write-ahead log mode."""
        if self._write_ahead and not self._in_write_ahead_log:
            _set_journal_mode(self.storage.engine, "WAL")
            self._in_write_ahead_log = True

    def close(self) -> None:
        """Leave the database a single file again (SQLite: from the write-ahead log back to a
        rollback journal, unless a reader holds it). The journal can still be used after."""
        if not self._in_write_ahead_log:
            return
        self.storage.engine.dispose()  # its pooled connections would keep the log open
        probe = sqlalchemy.create_engine(self.storage_url, connect_args={"timeout": 0})
        try:
            _set_journal_mode(probe, "DELETE")
            self._in_write_ahead_log = False
        except sqlalchemy.exc.OperationalError:
            pass  # a reader (export, optuna-dashboard) has it open: it stays in WAL mode, whole, until the next close
        finally:
            probe.dispose()

    def candidates(self) -> list[Candidate]:
        """Every journaled candidate in id order (copies: changing one changes nothing here).

        Trials first, then their params and attributes (committed with them): a candidate counts as
        finished once its state says so, and its rows are not read again."""
        with self.storage.engine.connect() as db:
            trials = db.execute(sqlalchemy.select(TRIALS.c.trial_id, TRIALS.c.number, TRIALS.c.state)
                                .where(TRIALS.c.study_id == self.study_id).order_by(TRIALS.c.number)).all()
            unknown = [t.trial_id for t in trials if t.trial_id not in self._finished]
            params, attrs = {i: {} for i in unknown}, {i: {} for i in unknown}
            if unknown:
                first = min(unknown)  # the unknown ones are the newest: read from the first of them on
                for table, name, value, into, decode in ((PARAMS, "param_name", "param_value", params, float),
                                                         (USER_ATTRS, "key", "value_json", attrs, json.loads)):
                    rows = db.execute(sqlalchemy.select(table.c.trial_id, table.c[name], table.c[value]).join(TRIALS)
                                      .where(TRIALS.c.study_id == self.study_id, table.c.trial_id >= first))
                    for trial_id, key, stored in rows:
                        if trial_id in into:
                            into[trial_id][key] = decode(stored)
        candidates = []
        for trial in trials:
            candidate = self._finished.get(trial.trial_id)
            if candidate is None:
                candidate = self._candidate(trial.number, trial.state, params[trial.trial_id], attrs[trial.trial_id])
                if candidate.finished:
                    self._finished[trial.trial_id] = candidate
            candidates.append(dataclasses.replace(candidate))
        return candidates

    def _candidate(self, number: int, state: TrialState, params: dict, attrs: dict) -> Candidate:
        """The candidate of one trial (its params are floats: every distribution is a FloatDistribution)."""
        finished = state in FINISHED and "status" in attrs
        return Candidate(
            id=number,
            generation=attrs["generation"],
            values=[params[name] for name in self.axis_names],
            status=attrs["status"] if finished else "pending",
            violation=attrs.get("violation", 0.0) if finished else 0.0,
            volumes={k: attrs[k] for k in VOLUME_KEYS if k in attrs} if finished else {},
            duration_s=attrs.get("duration_s") if finished else None,
            relocation_m=attrs.get("relocation_m"),
            detail=attrs.get("detail", "") if finished else "",
        )

    def propose(self, candidates: list[Candidate]) -> None:
        """Append a generation's proposals in one transaction (rejected ones finished at once);
        refused unless the first id is the journal's next trial number."""
        if not candidates:
            return
        now = _utc_now()
        self._writing()
        with self.storage.engine.begin() as db:
            db.execute(sqlalchemy.select(models.StudyModel.__table__.c.study_id)
                       .where(models.StudyModel.__table__.c.study_id == self.study_id).with_for_update())  # trial numbers are counted under this lock
            expected = db.execute(sqlalchemy.select(sqlalchemy.func.count()).select_from(TRIALS).where(TRIALS.c.study_id == self.study_id)).scalar()
            if candidates[0].id != expected:
                raise RunDirError(f"journal out of step: proposing candidate {candidates[0].id} but the journal has {expected}")
            db.execute(TRIALS.insert(), [
                {"number": c.id, "study_id": self.study_id, "state": TrialState.FAIL if c.finished else TrialState.WAITING,
                 "datetime_start": now, "datetime_complete": now if c.finished else None}
                for c in candidates
            ])
            ids = dict(db.execute(sqlalchemy.select(TRIALS.c.number, TRIALS.c.trial_id)
                                  .where(TRIALS.c.study_id == self.study_id, TRIALS.c.number >= expected)).all())
            rows = [(ids[c.id], c) for c in candidates]
            db.execute(PARAMS.insert(), [
                {"trial_id": trial_id, "param_name": name, "param_value": float(v), "distribution_json": distribution_to_json(FloatDistribution(v - 1.0, v + 1.0))}
                for trial_id, c in rows for name, v in zip(self.axis_names, map(float, c.values))
            ])
            db.execute(USER_ATTRS.insert(), [
                {"trial_id": trial_id, "key": key, "value_json": json.dumps(value)} for trial_id, c in rows for key, value in self._proposal_attrs(c).items()
            ])

    def _proposal_attrs(self, candidate: Candidate) -> dict:
        attrs = {"generation": candidate.generation}
        if candidate.relocation_m is not None:
            attrs["relocation_m"] = float(candidate.relocation_m)
        return attrs | (self._result_attrs(candidate) if candidate.finished else {})

    def finish(self, candidate: Candidate) -> bool:
        """Record an evaluated candidate in one transaction: its state, attributes and value.

        False (and nothing written) if another driver finished it first: each candidate is
        journaled exactly once (the state changes only from WAITING, checked by the UPDATE, which
        comes first so that a second driver waits on its row lock and then finds it finished).
        """
        value, value_type = models.TrialValueModel.value_to_stored_repr(candidate.volumes.get("feasible_m3", 0.0))
        self._writing()
        with self.storage.engine.begin() as db:
            trial_id = db.execute(sqlalchemy.select(TRIALS.c.trial_id).where(TRIALS.c.study_id == self.study_id, TRIALS.c.number == candidate.id)).scalar_one()
            done = db.execute(TRIALS.update().where(TRIALS.c.trial_id == trial_id, TRIALS.c.state == TrialState.WAITING)
                              .values(state=TrialState.COMPLETE, datetime_complete=_utc_now()))
            if done.rowcount != 1:
                return False  # nothing written
            db.execute(USER_ATTRS.insert(), [{"trial_id": trial_id, "key": k, "value_json": json.dumps(v)} for k, v in self._result_attrs(candidate).items()])
            db.execute(VALUES.insert().values(trial_id=trial_id, objective=0, value=value, value_type=value_type))
        return True

    @staticmethod
    def _result_attrs(candidate: Candidate) -> dict:
        attrs = {"status": candidate.status, "violation": float(candidate.violation)}
        attrs |= {k: float(v) for k, v in candidate.volumes.items()}
        if candidate.duration_s is not None:
            attrs["duration_s"] = float(candidate.duration_s)
        if candidate.detail:
            attrs["detail"] = candidate.detail
        return attrs


def _utc_now() -> datetime:
    """Now as RDBStorage stores times: naive UTC."""
    return datetime.now(timezone.utc).replace(tzinfo=None)


def _set_journal_mode(engine, mode: str) -> None:
    """SQLite's journal mode of the database behind `engine` (kept in the file)."""
    with engine.connect() as db:
        db.exec_driver_sql(f"PRAGMA journal_mode={mode}")


__all__ = ["Journal", "Candidate"]
