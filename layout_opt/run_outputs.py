"""What a run leaves in RUN_DIR besides its journal: candidates.csv and best/ (scene + summary)."""

import csv
import io
from pathlib import Path

from mss.evaluate import evaluate
from mss.files import staged_folder, write_atomic, write_text_atomic
from mss.scene import load_scene, save_scene

from .journal import VOLUME_KEYS, Candidate
from .outputs import json_bytes, summary


def write_candidates_csv(path: Path, candidates: list[Candidate], axis_names: list[str]) -> None:
    """One row per candidate: id, status, each design axis, the volumes, the relocation effort, the duration and why it failed."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["id", "status", *axis_names, *VOLUME_KEYS, "relocation_m", "duration_s", "detail"])
    for c in candidates:
        volumes = [repr(c.volumes[k]) if k in c.volumes else "" for k in VOLUME_KEYS]
        duration = f"{c.duration_s:.4f}" if c.duration_s is not None else ""
        relocation = repr(c.relocation_m) if c.relocation_m is not None else ""
        writer.writerow([c.id, c.status, *(repr(v) for v in c.values), *volumes, relocation, duration, c.detail])
    write_text_atomic(path, buffer.getvalue())


def write_best(folder: Path, layout, best: Candidate, baseline: Candidate) -> dict:
    """best/scene.yaml (a full scene) and best/summary.json (its evaluate summary, as loaded)."""
    with staged_folder(folder) as staging:  # the scene and its summary are swapped in together
        scene_path = staging / "scene.yaml"
        save_scene(layout, scene_path)
        reloaded = load_scene(scene_path)
        data = summary(evaluate(reloaded), reloaded.name, scene_path, "fast")
        baseline_volume = baseline.volumes.get("feasible_m3")
        best_volume = best.volumes["feasible_m3"]
        data["candidate"] = best.id
        data["baseline_volume_m3"] = baseline_volume
        data["improvement_m3"] = best_volume - baseline_volume if baseline_volume is not None else None
        data["improvement_ratio"] = best_volume / baseline_volume if baseline_volume else None
        write_atomic(staging / "summary.json", json_bytes(data))
    return data
