"""The `optimise` command: validate, open (or resume) RUN_DIR, run the search, write the results."""

import dataclasses
import json
import sys
from pathlib import Path

from rich.console import Console

from mss.files import write_text_atomic
from mss.grid import DEFAULT_MAX_POINTS, check_grid_size

from .errors import RunDirError
from .experiment import load_experiment
from .commands.outcome import Outcome
from .progress import Counter
from .recording import RECORDING_NAME, Recorder
from .run import Run, RunSettings, best_candidate
from .run_outputs import write_best, write_candidates_csv


RUN_INFO = "run.json"


def prepare_run_dir(run_dir: Path, resume: bool) -> None:
    """Refuse a non-empty RUN_DIR unless resuming; create it if missing."""
    if run_dir.exists() and not run_dir.is_dir():
        raise RunDirError(f"--out: '{run_dir}' exists and is not a folder; choose another path")
    if run_dir.is_dir() and any(run_dir.iterdir()) and not resume:
        raise RunDirError(f"--out: '{run_dir}' is not empty; pass --resume to continue that run, or choose a new folder")
    if resume and run_dir.is_dir() and any(run_dir.iterdir()) and not any((run_dir / n).is_file() for n in ("study.db", RUN_INFO)):
        raise RunDirError(f"--out: '{run_dir}' holds no study.db or {RUN_INFO}, so it is not a run folder of mss-layout; choose another path")
    run_dir.mkdir(parents=True, exist_ok=True)


def write_run_info(run_dir: Path, experiment_path: Path, experiment, settings: RunSettings, storage: str | None) -> None:
    """RUN_DIR/run.json: which experiment, scene and journal made the run (for export and review).

    `storage` is null for the default journal, RUN_DIR/study.db, so that a moved RUN_DIR works.
    """
    info = {
        "experiment": str(Path(experiment_path).resolve()),
        "scene": str(experiment.scene),
        "settings": dataclasses.asdict(settings),
        "storage": storage,
    }
    write_text_atomic(run_dir / RUN_INFO, json.dumps(info, indent=2) + "\n")


def read_run_info(run_dir: Path) -> dict:
    """The run.json of RUN_DIR; `RunDirError` if RUN_DIR is not a run folder."""
    path = Path(run_dir) / RUN_INFO
    if not path.is_file():
        raise RunDirError(f"'{run_dir}' is not a run folder of mss-layout optimise (no {RUN_INFO})")
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise RunDirError(f"{path}: corrupted ({error}); the journal study.db may still be intact") from None


def optimise(
    experiment_path: Path, run_dir: Path, overrides: dict, resume: bool, console: Console,
    record: bool = True, max_points: int = DEFAULT_MAX_POINTS, storage: str | None = None,
) -> Outcome:
    """Run (or resume) the search; the outcome's result is what `optimise --json` prints."""
    experiment, scene = load_experiment(experiment_path)
    check_grid_size(scene.workspace, max_points, experiment.scene)
    settings = RunSettings(**(experiment.optimiser.model_dump() | overrides))
    run = Run(experiment, scene, settings)
    prepare_run_dir(run_dir, resume)
    journal = run.open_journal(run_dir, storage)
    write_run_info(run_dir, experiment_path, experiment, settings, storage)
    recorder = Recorder(run_dir / RECORDING_NAME, scene, run.space, experiment, name=run_dir.name) if record else None
    already = {c.id for c in journal.candidates() if c.evaluated}
    try:
        with Counter(console, "optimise", settings.budget, "candidates", done=len(already)) as counter:
            seen = set(already)

            def on_finish(candidate, best):
                if recorder is not None:
                    recorder.on_finish(candidate, best)
                if candidate.evaluated:
                    seen.add(candidate.id)
                volume = f"{best.volumes['feasible_m3']:.3f} m^3 (#{best.id})" if best else "-"
                counter.update(len(seen), f"best {volume}")

            run.on_finish = on_finish
            candidates = run.execute()
    except KeyboardInterrupt:
        write_candidates_csv(run_dir / "candidates.csv", journal.candidates(), run.space.names)
        print(f"mss-layout optimise: interrupted; the journal is intact. Resume with: mss-layout optimise {experiment_path} --out {run_dir} --resume", file=sys.stderr)
        return Outcome(130, {"run_dir": str(run_dir), "error": "interrupted", "resume": f"mss-layout optimise {experiment_path} --out {run_dir} --resume"})
    finally:
        if recorder is not None:
            recorder.close()
    write_candidates_csv(run_dir / "candidates.csv", candidates, run.space.names)
    best = best_candidate(candidates)
    evaluated = sum(c.evaluated for c in candidates)
    result = {"run_dir": str(run_dir), "candidates": len(candidates), "evaluated": evaluated, "rejected": len(candidates) - evaluated}
    if best is None:
        console.print("no candidate met the constraints; nothing written to best/")
        return Outcome(1, result | {"best": None})
    data = write_best(run_dir / "best", run.space.layout(best.values, baseline=best.id == 0), best, candidates[0])
    console.print(
        f"best: candidate {best.id}, feasible {best.volumes['feasible_m3']:.3f} m^3 "
        f"(baseline {data['baseline_volume_m3']:.3f} m^3, {100 * (data['improvement_ratio'] - 1):+.1f}%); "
        f"{evaluated} evaluated, {len(candidates) - evaluated} rejected; wrote {run_dir}/"
    )
    best_result = {
        "candidate": best.id, "values": dict(zip(run.space.names, best.values)), "volume_m3": best.volumes,
        "baseline_volume_m3": data["baseline_volume_m3"], "improvement_m3": data["improvement_m3"],
        "improvement_ratio": data["improvement_ratio"], "scene": str(run_dir / "best" / "scene.yaml"),
    }
    return Outcome(0, result | {"best": best_result})
