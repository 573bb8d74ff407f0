"""The run journal: an Optuna study (by default RUN_DIR/study.db, `layout_opt.run_dir`), one trial per candidate.

Candidate id = trial number. A generation's proposals are written first, in one transaction
(WAITING, with their design vector; rejected ones straight away as FAIL with their status); an
evaluated candidate is then completed in one transaction (its attributes, value and state, so a
kill leaves it either WAITING, and it is simply re-run, or complete). Replaying the study gives every finished candidate,
and the proposals still owed an evaluation, so a run killed at any moment resumes losing nothing.
"""

import time
import warnings
from contextlib import contextmanager
from datetime import datetime
from dataclasses import dataclass, field
from urllib.parse import quote

import optuna
import sqlalchemy
from optuna.distributions import FloatDistribution
from optuna.exceptions import UpdateFinishedTrialError
from optuna.storages._rdb import models  # the tables behind RDBStorage, for one transaction per write
from optuna.trial import TrialState, create_trial

from mss import volume_keys

from .errors import RunDirError

STUDY_NAME = "mss-layout"
OPEN_ATTEMPTS = 5
FINISHED = (TrialState.COMPLETE, TrialState.FAIL)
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


def _refuse_foreign_database(engine, storage_url: str) -> None:
    """A database that holds tables but no Optuna study is someone else's: never add ours to it."""
    tables = sqlalchemy.inspect(engine).get_table_names()
    if tables and "studies" not in tables:
        shown = ", ".join(sorted(tables)[:5]) + (", ..." if len(tables) > 5 else "")
        raise RunDirError(f"{storage_url}: a database of another program (tables: {shown}), not an mss-layout journal; use a new RUN_DIR or --storage")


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
    """Reads and appends candidates of one run; `meta` identifies the run's experiment."""

    def __init__(self, storage_url: str, meta: dict, read_only: bool = False):
        optuna.logging.set_verbosity(optuna.logging.WARNING)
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
        self.storage_url = storage_url

    def _open(self, storage_url: str, read_only: bool = False):
        """Open (or create, unless `read_only`) the study; return the meta it holds (None if new)."""
        sqlite = storage_url.startswith("sqlite")
        engine = {"connect_args": {"timeout": 60}} if sqlite else {}
        probe = sqlalchemy.create_engine(storage_url, **engine)
        try:
            _refuse_foreign_database(probe, storage_url)
            _refuse_damaged_database(probe, storage_url)
        finally:
            probe.dispose()
        self.storage = optuna.storages.RDBStorage(storage_url, engine_kwargs=engine)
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

    def candidates(self) -> list[Candidate]:
        """Every journaled candidate in id order."""
        trials = self.study.get_trials(deepcopy=False)
        return [self._candidate(t) for t in sorted(trials, key=lambda t: t.number)]

    def _candidate(self, trial) -> Candidate:
        attrs = trial.user_attrs
        finished = trial.state in FINISHED and "status" in attrs
        return Candidate(
            id=trial.number,
            generation=attrs["generation"],
            values=[trial.params[name] for name in self.axis_names],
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
        storage, study_id = self.storage, self.study._study_id
        with self._transaction() as session:
            models.StudyModel.find_or_raise_by_id(study_id, session, for_update=True)  # trial numbers are counted under this lock
            expected = session.query(sqlalchemy.func.count(models.TrialModel.trial_id)).filter(models.TrialModel.study_id == study_id).scalar()
            if candidates[0].id != expected:
                raise RunDirError(f"journal out of step: proposing candidate {candidates[0].id} but the journal has {expected}")
            for candidate in candidates:
                storage._get_prepared_new_trial(study_id, self._proposal_trial(candidate), session)

    def _proposal_trial(self, candidate: Candidate):
        values = [float(v) for v in candidate.values]
        params = dict(zip(self.axis_names, values))
        distributions = {name: FloatDistribution(v - 1.0, v + 1.0) for name, v in params.items()}
        attrs = {"generation": candidate.generation}
        if candidate.relocation_m is not None:
            attrs["relocation_m"] = float(candidate.relocation_m)
        state = TrialState.WAITING
        if candidate.finished:
            attrs |= self._result_attrs(candidate)
            state = TrialState.FAIL
        return create_trial(state=state, params=params, distributions=distributions, user_attrs=attrs)

    def finish(self, candidate: Candidate) -> bool:
        """Record an evaluated candidate in one transaction: its attributes, value and state.

        False (and nothing written) if another driver finished it first: each candidate is
        journaled exactly once (the state changes only from WAITING, checked by the UPDATE).
        """
        storage, study_id = self.storage, self.study._study_id
        with self._transaction() as session:
            trial = session.query(models.TrialModel).filter_by(study_id=study_id, number=candidate.id).one()
            if trial.state.is_finished():
                return False
            try:
                for key, value in self._result_attrs(candidate).items():
                    storage._set_trial_attr_without_commit(session, models.TrialUserAttributeModel, trial.trial_id, key, value)
                storage._set_trial_value_without_commit(session, trial, 0, candidate.volumes.get("feasible_m3", 0.0))
            except UpdateFinishedTrialError:
                session.rollback()
                return False
            session.flush()
            table = models.TrialModel.__table__
            done = session.execute(
                table.update().where(table.c.trial_id == trial.trial_id, table.c.state == TrialState.WAITING)
                .values(state=TrialState.COMPLETE, datetime_complete=datetime.now())
            )
            if done.rowcount != 1:
                session.rollback()
                return False
        return True

    @contextmanager
    def _transaction(self):
        """One session of the study's storage, committed at the end (rolled back on an error).

        Optuna's public calls commit once each (about 15 commits per candidate, a few ms each on
        SQLite); its own session helpers do the same work inside one transaction here.
        """
        session = self.storage.scoped_session()
        try:
            yield session
            session.commit()
        except BaseException:
            session.rollback()
            raise
        finally:
            session.close()

    @staticmethod
    def _result_attrs(candidate: Candidate) -> dict:
        attrs = {"status": candidate.status, "violation": float(candidate.violation)}
        attrs |= {k: float(v) for k, v in candidate.volumes.items()}
        if candidate.duration_s is not None:
            attrs["duration_s"] = float(candidate.duration_s)
        if candidate.detail:
            attrs["detail"] = candidate.detail
        return attrs


__all__ = ["Journal", "Candidate"]
