"""RUN_DIR, the folder of one optimise run: every file in it is named, written and read here.

    study.db         the journal (`layout_opt.journal`), unless --storage names another database
    run.json         which experiment, scene, settings and journal made the run
    run.lock         held by the process working in RUN_DIR
    candidates.csv   one row per candidate (rewritten at the end, and after Ctrl-C)
    best/            scene.yaml and summary.json of the best layout
    recording.rrd    the review recording (`layout_opt.recording`), unless --no-record

`open_run` reads a run back (never writing to it) for export and review, refusing a foreign,
corrupted or outdated RUN_DIR in one line.
"""

import csv
import dataclasses
import fcntl
import io
import json
import os
import shutil
import socket
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from mss import MssError, staged_folder, write_atomic, write_text_atomic

from .errors import RunDirError
from .run_settings import RunSettings

if TYPE_CHECKING:  # the search stack (Optuna, the evaluator) is imported where it is used
    from mss import Scene

    from .design_space import DesignSpace
    from .journal import Candidate

STUDY_FILE = "study.db"
RUN_INFO = "run.json"
LOCK_NAME = "run.lock"
CANDIDATES_FILE = "candidates.csv"
BEST_FOLDER = "best"
RECORDING_FILE = "recording.rrd"


def journal_url(run_dir: Path, storage: str | None = None) -> str:
    """The journal's database URL: `storage` if given, else SQLite in RUN_DIR/study.db."""
    return storage or f"sqlite:///{Path(run_dir).resolve() / STUDY_FILE}"


def study_path(run_dir: Path) -> Path:
    return Path(run_dir) / STUDY_FILE


def recording_path(run_dir: Path) -> Path:
    return Path(run_dir) / RECORDING_FILE


def best_scene_path(run_dir: Path) -> Path:
    return Path(run_dir) / BEST_FOLDER / "scene.yaml"


def prepare(run_dir: Path, resume: bool):
    """Refuse a non-empty RUN_DIR unless resuming; create it if missing; return its held lock."""
    if run_dir.exists() and not run_dir.is_dir():
        raise RunDirError(f"--out: '{run_dir}' exists and is not a folder; choose another path")
    if run_dir.is_dir():
        _refuse_if_in_use(run_dir)
    entries = [p for p in run_dir.iterdir() if p.name != LOCK_NAME] if run_dir.is_dir() else []
    if entries and not resume:
        raise RunDirError(f"--out: '{run_dir}' is not empty; pass --resume to continue that run, or choose a new folder")
    if resume and entries and not any((run_dir / n).is_file() for n in (STUDY_FILE, RUN_INFO)):
        raise RunDirError(f"--out: '{run_dir}' holds no {STUDY_FILE} or {RUN_INFO}, so it is not a run folder of mss-layout; choose another path")
    run_dir.mkdir(parents=True, exist_ok=True)
    return _lock(run_dir)


def check_writable(run_dir: Path) -> None:
    """Refuse to resume in a RUN_DIR whose folder or journal cannot be written (a read-only copy
    or mount): one line saying so, before anything is announced or opened."""
    for path in (run_dir, run_dir / STUDY_FILE):
        if path.exists() and not os.access(path, os.W_OK):
            what = "the folder" if path == run_dir else f"its journal {STUDY_FILE}"
            raise RunDirError(
                f"--out: '{run_dir}' is read-only ({what} cannot be written), so the run cannot be resumed there; "
                "copy the folder to a writable place and resume the copy (export and edit read it as it is)"
            )


def _lock(run_dir: Path):
    """An exclusive lock on RUN_DIR/run.lock, held while the returned file is open (a killed
    process releases it with its file descriptors). The file exists while the lock is held only
    (`release` removes it), so a refused or finished command leaves RUN_DIR as it was."""
    path = run_dir / LOCK_NAME
    while True:
        handle = open(path, "a+")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read()
            handle.close()
            raise _in_use(run_dir, holder) from None
        try:
            if os.stat(path).st_ino == os.fstat(handle.fileno()).st_ino:
                break
        except FileNotFoundError:
            pass
        handle.close()  # its holder released and removed it meanwhile: lock the file there now
    handle.truncate(0)
    handle.write(f"mss-layout process {os.getpid()} on {socket.gethostname()}\n")
    handle.flush()
    return handle


def release(lock) -> None:
    """Let go of RUN_DIR's lock: remove its file, then close it (in that order, so that a process
    that opened the file meanwhile finds it removed and locks a new one)."""
    Path(lock.name).unlink(missing_ok=True)
    lock.close()


def _in_use(run_dir: Path, lock_text: str) -> RunDirError:
    """The refusal of a RUN_DIR whose lock is held; `lock_text` is what its holder wrote in it."""
    holder = lock_text.strip() or "another process"
    return RunDirError(f"--out: '{run_dir}' is in use by {holder}; wait until it ends, or choose another folder")


def _refuse_if_in_use(run_dir: Path) -> None:
    """Refuse RUN_DIR while another process holds its lock (testing it changes nothing)."""
    path = run_dir / LOCK_NAME
    if not path.is_file():
        return
    with open(path) as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            raise _in_use(run_dir, handle.read()) from None


def write_info(run_dir: Path, experiment_path: Path, experiment, settings: RunSettings, storage: str | None) -> None:
    """RUN_DIR/run.json: which experiment, scene, settings and journal made the run.

    `storage` is null for the default journal, RUN_DIR/study.db, so that a moved RUN_DIR works;
    the experiment is kept where it is and relative to RUN_DIR, so that a moved project folder works.
    """
    info = {
        "experiment": str(Path(experiment_path).resolve()),
        "experiment_from_run_dir": os.path.relpath(Path(experiment_path).resolve(), Path(run_dir).resolve()),
        "scene": str(experiment.scene),
        "settings": dataclasses.asdict(settings),
        "storage": storage,
    }
    write_text_atomic(run_dir / RUN_INFO, json.dumps(info, indent=2) + "\n")


def read_info(run_dir: Path) -> dict:
    """The run.json of RUN_DIR; `RunDirError` if RUN_DIR is not a run folder (read without the
    search stack, so that export refuses such a folder before loading it)."""
    if not Path(run_dir).is_dir():
        raise RunDirError(f"RUN_DIR '{run_dir}' is not a folder; give the --out folder of an mss-layout optimise run")
    path = Path(run_dir) / RUN_INFO
    if not path.is_file():
        raise RunDirError(f"'{run_dir}' is not a run folder of mss-layout optimise (no {RUN_INFO})")
    try:
        info = json.loads(path.read_text())
        RunSettings(**info["settings"])
        return info
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError) as error:
        raise RunDirError(f"{path}: corrupted ({type(error).__name__}: {error}); restore it from a copy (the journal {STUDY_FILE} may still be intact), or start a new RUN_DIR") from None


@contextmanager
def undone_if_refused(run_dir: Path, before: set[str] | None, journal_empty):
    """On a refusal while nothing is journaled, remove what this process added to RUN_DIR (all of
    it if it created RUN_DIR): a refusal leaves the folder as it was."""
    try:
        yield
    except (MssError, OSError, KeyboardInterrupt):
        if journal_empty():
            if before is None:
                shutil.rmtree(run_dir, ignore_errors=True)
            else:
                for path in run_dir.iterdir():
                    if path.name not in before:
                        shutil.rmtree(path) if path.is_dir() else path.unlink(missing_ok=True)
        raise


def write_candidates(run_dir: Path, candidates: "list[Candidate]", axis_names: list[str]) -> None:
    """RUN_DIR/candidates.csv, one row per candidate: id, status, each design axis, the volumes,
    the relocation effort, the duration and why it failed."""
    from .journal import VOLUME_KEYS

    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["id", "status", *axis_names, *VOLUME_KEYS, "relocation_m", "duration_s", "detail"])
    for c in candidates:
        volumes = [repr(c.volumes[k]) if k in c.volumes else "" for k in VOLUME_KEYS]
        duration = f"{c.duration_s:.4f}" if c.duration_s is not None else ""
        relocation = repr(c.relocation_m) if c.relocation_m is not None else ""
        writer.writerow([c.id, c.status, *(repr(v) for v in c.values), *volumes, relocation, duration, c.detail])
    write_text_atomic(Path(run_dir) / CANDIDATES_FILE, buffer.getvalue())


def write_best(run_dir: Path, layout, best: "Candidate", baseline: "Candidate") -> dict:
    """RUN_DIR/best/scene.yaml (a full scene) and best/summary.json (its evaluate summary, as
    loaded, with the candidate and its improvement over the baseline); returns that summary."""
    from mss import evaluate_scene, load_scene, save_scene

    from .evaluation_files import json_bytes, summary

    with staged_folder(Path(run_dir) / BEST_FOLDER) as staging:  # the scene and its summary are swapped in together
        scene_path = staging / "scene.yaml"
        save_scene(layout, scene_path)
        reloaded = load_scene(scene_path, known=layout.mesh_bodies())  # the meshes checked unchanged, not parsed again
        # Equal by value, the layout is evaluated for it (the same mesh bodies, whose structures
        # are built, either way: `known` gives the reloaded scene the run's bodies).
        evaluated = layout if reloaded == layout else reloaded
        data = summary(evaluate_scene(evaluated), reloaded.name, scene_path, "fast")
        baseline_volume = baseline.volumes.get("feasible_m3")
        best_volume = best.volumes["feasible_m3"]
        data["candidate"] = best.id
        data["baseline_volume_m3"] = baseline_volume
        data["improvement_m3"] = best_volume - baseline_volume if baseline_volume is not None else None
        data["improvement_ratio"] = best_volume / baseline_volume if baseline_volume else None
        write_atomic(staging / "summary.json", json_bytes(data))
    return data


# --- reading a run back ----------------------------------------------------------------------


@dataclass(frozen=True)
class RunView:
    """A run folder as read back: what made it and what its journal holds."""

    run_dir: Path
    experiment_path: Path
    experiment: object  # layout_opt.experiment.Experiment
    scene: "Scene"  # the baseline
    space: "DesignSpace"
    settings: RunSettings
    candidates: "list[Candidate]"

    def layout(self, candidate: "Candidate") -> "Scene":
        return self.space.layout(candidate.values, baseline=candidate.id == 0)


def open_run(run_dir, progress=None) -> RunView:
    """Read RUN_DIR (never writing to it); `RunDirError` in one line if it is not a usable run.
    `progress(stage, done, total)` hears the load steps of large mesh files."""
    from .experiment import load_experiment
    from .journal import JOURNAL_ERRORS, Journal, database_problem, describe_difference, read_only_url, stored_meta
    from .run import Run, run_meta

    run_dir = Path(run_dir)
    info = read_info(run_dir)
    try:
        places = [Path(info["experiment"])]
        settings = RunSettings(**info["settings"])
    except (KeyError, TypeError) as error:
        raise RunDirError(f"{run_dir}/{RUN_INFO}: corrupted (missing or bad key {error}); it was not written by mss-layout optimise") from None
    if isinstance(info.get("experiment_from_run_dir"), str):  # a project folder moved or copied whole: its own
        places.insert(0, (run_dir / info["experiment_from_run_dir"]).resolve())
    experiment_path = next((place for place in places if place.is_file()), None)
    if experiment_path is None:
        raise RunDirError(f"{run_dir}/{RUN_INFO}: the run's experiment {places[-1]} no longer exists; restore it to export this run")
    experiment, scene = load_experiment(experiment_path, progress)
    run = Run(experiment, scene, settings)  # as optimise builds it: the same space and optimiser, so the same meta
    space = run.space
    meta = run_meta(experiment, settings, space, run.optimiser)
    storage = read_only_url(journal_url(run_dir, info.get("storage")))  # works in a read-only RUN_DIR
    stored = stored_meta(storage, f"{run_dir}/{STUDY_FILE}")
    if stored != meta:
        raise RunDirError(
            f"{run_dir}: the experiment {experiment_path}, its scene or a mesh changed since this run "
            f"(changed: {describe_difference(stored, meta)}); export needs them as they were when the run was made"
        )
    try:
        candidates = Journal(storage, meta, read_only=True).candidates()
    except JOURNAL_ERRORS as error:  # e.g. a damaged page past the study's header
        raise RunDirError(f"{run_dir}/{STUDY_FILE}: the journal cannot be read ({database_problem(error)}); restore it from a copy") from None
    return RunView(run_dir, experiment_path, experiment, scene, space, settings, candidates)
