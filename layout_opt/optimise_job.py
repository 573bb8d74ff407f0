"""The optimise job behind `mss-layout optimise` (whose flags `layout_opt.commands.optimise` parses):
validate, open (or resume) RUN_DIR (`layout_opt.run_dir`), run the search, write the results.

A run is what it claims to be: RUN_DIR/run.json keeps the settings it was started with, and a
`--resume` runs on with those (a different value is refused, naming it and the stored one; a
larger `--budget` extends the run, said so). RUN_DIR is locked while a process works in it. A
refusal leaves no RUN_DIR behind, and an existing one as it was.
"""

import collections
import dataclasses
import os
import sys
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

from rich.console import Console

from mss import DEFAULT_MAX_POINTS, check_grid_size

from . import run_dir as files
from .commands.outcome import Outcome
from .errors import NoAdmissibleLayout, RunDirError, RunSettingsError, SchedulerError
from .experiment import ExperimentError, load_experiment
from .progress import Counter
from .run_settings import RunSettings

if TYPE_CHECKING:  # the search stack (Optuna, rerun, the evaluator) is imported where it runs
    from .run import Run


WORKERS_PER_CORE = 4  # more worker processes than this per core only thrash
MAX_SEED = 2**32 - 1  # numpy's legacy generators (and CMA-ES) take 32-bit seeds
RESUMABLE = ("method", "budget", "seed", "workers", "executor")  # run.json settings a resume must keep


def check_settings(settings: RunSettings, overrides: dict, experiment_path: Path, max_points: int) -> None:
    """Refuse settings that would hang or exhaust the machine, naming the flag or the file's key."""

    def refuse(key: str, problem: str, fix: str):
        where = f"--{key} {overrides[key]}" if key in overrides else f"{experiment_path}: optimiser.{key}"
        raise RunSettingsError(f"{where}: {problem} ({fix})")

    cores = os.cpu_count() or 1
    if settings.workers > WORKERS_PER_CORE * cores:
        refuse("workers", f"more than {WORKERS_PER_CORE} worker processes per core ({cores} cores here)",
               f"use at most {WORKERS_PER_CORE * cores}")
    if settings.seed > MAX_SEED:
        refuse("seed", f"must be below 2^32 ({MAX_SEED + 1:,})", "choose a smaller seed")
    if settings.method == "exhaustive" and settings.budget > max_points:
        refuse("budget", f"an exhaustive grid of {settings.budget:,} layouts is more than --max-points {max_points:,}",
               "lower the budget, or raise --max-points")
    if settings.executor == "dask" and settings.scheduler not in (None, "local"):
        from distributed.comm.addressing import parse_address, parse_host_port
        from distributed.comm.registry import get_backend

        try:
            scheme, location = parse_address(settings.scheduler)
            get_backend(scheme)
            if scheme in ("tcp", "tls", "ws", "wss"):
                parse_host_port(location)
        except (ValueError, TypeError) as error:
            raise SchedulerError(f"--scheduler '{settings.scheduler}': not a scheduler address ({error}); give tcp://HOST:PORT or 'local'") from None


def resumed_settings(run_dir: Path, info: dict, file_settings: RunSettings, overrides: dict, storage: str | None, console: Console):
    """(settings, storage) of a resume: those of run.json; a flag that differs is refused, except a
    larger --budget (an extension, announced; not for an optimiser that plans by the budget)."""
    from .optimisers import optimiser_class

    files.check_writable(run_dir)
    stored = RunSettings(**info["settings"])
    settings = stored
    for key, value in overrides.items():
        old = getattr(stored, key)
        plans_by_budget = key == "budget" and optimiser_class(stored.method).plans_by_budget
        if value == old or key not in RESUMABLE:
            settings = dataclasses.replace(settings, **{key: value})
        elif key == "budget" and value > old and not plans_by_budget:
            settings = dataclasses.replace(settings, budget=value)  # announced once the journal opened
        else:
            raise RunSettingsError(
                f"--{key} {value}: the run in {run_dir} was made with {key} {old} ({files.RUN_INFO}); "
                f"resume without --{key} (or with --{key} {old}), or start a new RUN_DIR"
                + (" (a larger --budget extends it)" if key == "budget" and not plans_by_budget else "")
                + (f"; {stored.method} plans its stages by the budget, so its runs cannot be extended" if key == "budget" and plans_by_budget else "")
            )
    ignored = [f"{k} {getattr(file_settings, k)}" for k in RESUMABLE if k not in overrides and getattr(file_settings, k) != getattr(stored, k)]
    if ignored:
        kept = ", ".join(f"{k} {getattr(stored, k)}" for k in RESUMABLE if k not in overrides and getattr(file_settings, k) != getattr(stored, k))
        console.print(f"resuming with the run's settings ({kept}), not the file's ({', '.join(ignored)})")
    stored_storage = info.get("storage")
    if storage is not None and storage != stored_storage:
        raise RunSettingsError(
            f"--storage {storage}: the run in {run_dir} journals to {stored_storage or 'RUN_DIR/study.db'} ({files.RUN_INFO}); "
            "resume without --storage, or start a new RUN_DIR"
        )
    if stored_storage is None:
        journal = files.study_path(run_dir)
        if not journal.is_file() or journal.stat().st_size == 0:
            state = "is empty (0 bytes)" if journal.is_file() else "is missing"
            raise RunDirError(f"{journal}: the run's journal {state}, so the run cannot be resumed; restore it, or start a new RUN_DIR")
    return settings, stored_storage


def _front_method(experiment, overrides: dict) -> dict:
    """With a trade-off, `auto` (the file's, the flag's, or the default) means the multi-objective optimiser."""
    from .optimisers import FRONT_METHOD

    if experiment.objective.trade_off and overrides.get("method", experiment.optimiser.method) == "auto":
        return {"method": FRONT_METHOD}
    return {}


def optimise(
    experiment_path: Path, run_dir: Path, overrides: dict, resume: bool, console: Console,
    record: bool = True, max_points: int = DEFAULT_MAX_POINTS, storage: str | None = None,
) -> Outcome:
    """Run (or resume) the search; the outcome's result is what `optimise --json` prints.

    Ctrl-C at any moment ends it with status 130 and says how to resume."""
    hint = f"mss-layout optimise {experiment_path} --out {run_dir} --resume"
    try:
        return _optimise(experiment_path, run_dir, overrides, resume, console, record, max_points, storage)
    except KeyboardInterrupt:
        if (run_dir / files.RUN_INFO).is_file():
            print(f"mss-layout optimise: interrupted; the journal is intact. Resume with: {hint}", file=sys.stderr)
        else:
            print(f"mss-layout optimise: interrupted before the run started; run the command again: {hint}", file=sys.stderr)
        return Outcome(130, {"run_dir": str(run_dir), "error": "interrupted", "resume": hint})


def _optimise(experiment_path, run_dir, overrides, resume, console, record, max_points, storage) -> Outcome:
    from .progress import mesh_progress

    with mesh_progress(console) as progress:
        experiment, scene = load_experiment(experiment_path, progress)
    check_grid_size(scene.workspace, max_points, experiment.scene)
    # The search stack (Optuna, rerun, the evaluator) once the files are known to be good.
    from .executors import make_executor
    from .journal import JOURNAL_ERRORS, check_storage_url, database_problem
    from .recording import Recorder
    from .run import Run

    settings = RunSettings(**(experiment.optimiser.model_dump() | overrides | _front_method(experiment, overrides)))
    info = files.read_info(run_dir) if resume and (run_dir / files.RUN_INFO).is_file() else None
    if info is not None:
        settings, storage = resumed_settings(run_dir, info, settings, overrides, storage, console)
    check_settings(settings, overrides, experiment_path, max_points)
    if storage is not None:
        check_storage_url(storage)
    run = Run(experiment, scene, settings)
    held = [axis.name for axis in run.space.axes if axis.group == "obstacles"]
    if settings.method == "refine" and held:
        warnings.warn(f"--method refine moves pulleys only: {', '.join(held)} stay as the scene has them; use cmaes to move obstacles too")
    run.sole_driver = storage is None  # RUN_DIR/study.db under RUN_DIR's lock: every older claim is a dead driver's
    before = {p.name for p in run_dir.iterdir()} if run_dir.is_dir() else None
    lock = files.prepare(run_dir, resume)
    try:
        executor = None
        with files.undone_if_refused(run_dir, before, lambda: _journal_empty(run)):
            journal = run.open_journal(files.journal_url(run_dir, storage))
            executor = make_executor(run.space, experiment, settings.workers, settings.executor, settings.scheduler)
            if info is None or settings != RunSettings(**info["settings"]):
                files.write_info(run_dir, experiment_path, experiment, settings, storage)
            if info is not None and settings.budget > info["settings"]["budget"]:
                console.print(f"extending the run in {run_dir}: budget {info['settings']['budget']} -> {settings.budget}")
        recorder = Recorder(files.recording_path(run_dir), scene, run.space, experiment, name=run_dir.name) if record else None
        try:
            candidates = _search(run, executor, recorder, console)
        except NoAdmissibleLayout as error:
            raise ExperimentError(experiment_path, "constraints", str(error)) from None
        except KeyboardInterrupt:
            _write_csv_if_readable(run_dir, journal, run.space.names)
            raise
        except JOURNAL_ERRORS as error:  # a damaged page, a full disk under the journal
            raise RunDirError(f"{journal.storage_url}: the journal failed ({database_problem(error)}); free the disk or restore the journal, then resume with --resume") from None
        finally:
            if recorder is not None:
                recorder.close()
        return _finish(run, run_dir, candidates, console)
    finally:
        if run.journal is not None:  # closed by the run too; here also after a refusal
            run.journal.close()
        files.release(lock)


def _journal_empty(run: "Run") -> bool:
    """Nothing journaled yet (a journal that cannot be read counts as not empty: keep it)."""
    try:
        return run.journal is None or not run.journal.candidates()
    except Exception:  # noqa: BLE001 - only decides whether to tidy up after a refusal
        return False


def _search(run: "Run", executor, recorder, console: Console):
    already = {c.id for c in run.journal.candidates() if c.evaluated}
    with Counter(console, "optimise", run.settings.budget, "candidates", done=len(already)) as counter:
        seen = set(already)

        def on_finish(candidate, best):
            if recorder is not None:
                recorder.on_finish(candidate, best)
            if candidate.evaluated:
                seen.add(candidate.id)
            volume = f"{best.volumes['feasible_m3']:.3f} m^3 (#{best.id})" if best else "-"
            counter.update(len(seen), f"best {volume}")

        run.on_finish = on_finish
        return run.execute(executor)


def _write_csv_if_readable(run_dir: Path, journal, axis_names) -> None:
    """candidates.csv after an interrupt, if the journal answers (a query cut short may leave the
    connection unusable; the journal itself is intact and a resume rewrites the CSV)."""
    try:
        files.write_candidates(run_dir, journal.candidates(), axis_names)
    except Exception:  # noqa: BLE001 - any failure here only postpones the CSV to the resume
        pass


def _finish(run: "Run", run_dir: Path, candidates, console: Console) -> Outcome:
    from .pareto import PARETO_NAME, write_pareto_csv
    from .run import best_candidate

    files.write_candidates(run_dir, candidates, run.space.names)
    front = write_pareto_csv(run_dir / PARETO_NAME, candidates, run.space.names) if run.experiment.objective.trade_off else None
    best = best_candidate(candidates)
    evaluated = sum(c.evaluated for c in candidates)
    result = {"run_dir": str(run_dir), "candidates": len(candidates), "evaluated": evaluated, "rejected": len(candidates) - evaluated}
    if best is None:
        broke = collections.Counter(c.status.partition(":")[2] for c in candidates if ":" in c.status)
        reasons = ", ".join(f"{count} broke {name}" for name, count in broke.most_common())
        console.print(f"no candidate met the constraints ({reasons}); nothing written to best/", markup=False, highlight=False)
        return Outcome(1, result | {"best": None})
    data = files.write_best(run_dir, run.space.layout(best.values, baseline=best.id == 0), best, candidates[0])
    ratio, baseline = data["improvement_ratio"], data["baseline_volume_m3"]
    if ratio is not None:
        versus = f"baseline {baseline:.3f} m^3, {100 * (ratio - 1):+.1f}%"
    elif baseline is not None:
        versus = "the baseline has no feasible volume"
    else:
        versus = f"the baseline is {candidates[0].status}, so it has no volume"
    on_bounds = [] if best.id == 0 else run.space.near_bounds(best.values)
    warning = "".join(f"; warning: {near.words}" for near in on_bounds)
    console.print(
        f"best: candidate {best.id}, feasible {best.volumes['feasible_m3']:.3f} m^3 ({versus}); "
        f"{evaluated} evaluated, {len(candidates) - evaluated} rejected; wrote {run_dir}/{warning}",
        markup=False, highlight=False,
    )
    if front is not None:
        console.print(f"front: {len(front)} layout(s) from relocation {front[0].relocation_m:.2f} m to {front[-1].relocation_m:.2f} m in {run_dir}/{PARETO_NAME}")
        result["front"] = [{"candidate": c.id, "feasible_m3": c.volumes["feasible_m3"], "relocation_m": c.relocation_m} for c in front]
    best_result = {
        "candidate": best.id, "values": dict(zip(run.space.names, best.values)), "volume_m3": best.volumes,
        "baseline_volume_m3": data["baseline_volume_m3"], "improvement_m3": data["improvement_m3"],
        "improvement_ratio": data["improvement_ratio"], "scene": str(files.best_scene_path(run_dir)),
        "near_bounds": [{"axis": n.axis.name, "value": n.value, "side": n.side} for n in on_bounds],
    }
    return Outcome(0, result | {"best": best_result})
