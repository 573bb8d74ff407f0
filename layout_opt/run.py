"""One optimisation run: propose a generation, reject what breaks a constraint, evaluate the rest
in parallel, journal each as it finishes, and repeat until the budget is spent.

Reproducible and resumable: candidate 0 is the baseline (generation 0); generation g >= 1 is
proposed from the seed and the journal of generations < g only, with a fixed size; a run killed
at any moment is resumed from the journal (finished candidates are kept, pending ones re-run
with their stored design), and ends with the candidates of an uninterrupted run.
"""

import hashlib
import json
import time
from pathlib import Path

import numpy as np

from .constraints import first_violation
from .design_space import DesignSpace
from .executors import make_executor
from .errors import RunDirError
from .claims import Claims, SoleDriver
from .journal import STUDY_NAME, Candidate, Journal
from .optimisers import Told, make_optimiser
from .optimisers.base import Optimiser
from .relocation import RelocationEffort
from .run_settings import RunSettings

PROPOSAL_CAP = 10  # a run stops after this many times `budget` proposals at most
WAIT_S = 0.2  # s between looks at a journal another driver is writing


def mesh_hashes(scene) -> dict[str, str]:
    """{obstacle name: sha256 of its mesh file's bytes}: the geometry a run was made with (hashed
    from the bytes the mesh was loaded from, not read again)."""
    return {o.name: o.mesh_body.sha256 for o in scene.obstacles if o.mesh is not None}


def run_meta(experiment, settings: RunSettings, space: DesignSpace, optimiser: Optimiser) -> dict:
    """What a resumed run must share with the journal: everything that shapes the proposals,
    the contents of every mesh included. Contents, not places: the scene's absolute path is left
    out, so a project folder moved or copied elsewhere resumes."""
    shaping = experiment.model_dump(mode="json", exclude={"optimiser", "scene"})
    shaping["scene_sha256"] = hashlib.sha256(Path(experiment.scene).read_bytes()).hexdigest()
    if experiment.paths:  # their rows, as read: a changed path file is another run
        shaping["required_paths_sha256"] = [hashlib.sha256(p.points.tobytes()).hexdigest() for p in experiment.paths]
    return {
        "experiment_sha256": hashlib.sha256(json.dumps(shaping, sort_keys=True).encode()).hexdigest(),
        "meshes_sha256": mesh_hashes(space.scene),
        "axes": space.names,
        "method": settings.method,
        "seed": settings.seed,
        "generation_size": optimiser.generation_size,
    } | optimiser.shaping


def told(candidates: list[Candidate]) -> list[Told]:
    return [
        Told(c.id, c.generation, np.array(c.values), c.status, c.volumes.get("feasible_m3"), c.violation, c.relocation_m)
        for c in candidates
        if c.finished
    ]


def best_candidate(candidates: list[Candidate]) -> Candidate | None:
    """The largest feasible volume among candidates meeting every constraint; ties: lowest id."""
    ok = [c for c in candidates if c.status == "ok"]
    return max(ok, key=lambda c: (c.volumes["feasible_m3"], -c.id)) if ok else None


class Run:
    """Drives one run over a journal; `on_finish(candidate, best)` reports progress."""

    def __init__(self, experiment, scene, settings: RunSettings, on_finish=None):
        self.experiment, self.settings, self.journal = experiment, settings, None
        self.space = DesignSpace.from_experiment(experiment, scene)
        self.relocation = RelocationEffort(scene, self.space.movable_obstacles)
        self.optimiser = make_optimiser(settings.method, self.space, settings.seed, settings.budget, experiment.constraints)
        self.on_finish = on_finish or (lambda candidate, best: None)
        self.sole_driver = False  # True: no other driver shares the journal, so no claim in it is alive

    def open_journal(self, storage_url: str) -> Journal:
        """Create or reopen the journal at the database URL (`layout_opt.run_dir.journal_url`)."""
        meta = run_meta(self.experiment, self.settings, self.space, self.optimiser)
        self.journal = Journal(storage_url, meta, sole_writer=self.sole_driver)
        return self.journal

    def _proposals(self, generation: int, candidates: list[Candidate]) -> list[np.ndarray]:
        if generation == 0:
            return [self.space.baseline]
        history = told([c for c in candidates if c.generation < generation])
        return self.optimiser.propose(generation, history)

    def _journal_generation(self, generation: int, candidates: list[Candidate]) -> list[Candidate]:
        """Journal what generation `generation` still lacks; return its candidates."""
        first_id = sum(1 for c in candidates if c.generation < generation)
        evaluated = sum(1 for c in candidates if c.generation < generation and c.evaluated)
        members, new = [], []
        if evaluated >= self.settings.budget:
            return members
        for offset, values in enumerate(self._proposals(generation, candidates)):
            if evaluated >= self.settings.budget or first_id + offset >= PROPOSAL_CAP * self.settings.budget:
                break
            candidate_id = first_id + offset
            if candidate_id < len(candidates):
                candidate = candidates[candidate_id]
                if candidate.generation != generation or not np.allclose(candidate.values, values, rtol=0, atol=1e-12):
                    raise RunDirError(f"journal candidate {candidate_id} does not match this experiment's proposal; use a new RUN_DIR")
            else:
                candidate = Candidate(candidate_id, generation, [float(v) for v in values], relocation_m=0.0)
                if generation > 0:
                    layout = self.space.layout(values)
                    candidate.relocation_m = self.relocation(layout)
                    violation = first_violation(layout, self.space.movable_obstacles, self.experiment.constraints)
                    if violation is not None:
                        candidate.status, candidate.violation = f"rejected:{violation.constraint}", violation.amount
                new.append(candidate)
            members.append(candidate)
            evaluated += not candidate.status.startswith("rejected")
        self.journal.propose(new)
        return members

    def execute(self, executor=None) -> list[Candidate]:
        """Run (or resume) to the end on `executor` (default: as the settings say; closed at the
        end either way); return every candidate.

        Other drivers may share the journal: a generation is journaled by whoever claims it, a
        candidate evaluated by whoever claims it, and a driver waits for the others' candidates
        (taking over those whose driver is gone) before it proposes the next generation.
        """
        if executor is None:
            executor = make_executor(self.space, self.experiment, self.settings.workers, self.settings.executor, self.settings.scheduler)
        # The sole driver (RUN_DIR/study.db under RUN_DIR's lock) needs no claims: a dead driver's are void
        claims = SoleDriver() if self.sole_driver else Claims(self.journal.storage_url, STUDY_NAME)
        try:
            generation = 0
            while members := self._claimed_generation(generation, claims):
                known_best = best_candidate(self.journal.candidates())
                for candidate in members:
                    if candidate.finished:
                        self.on_finish(candidate, known_best)
                while pending := {c.id: c for c in self._members(generation) if not c.finished}:
                    mine = {i: c for i, c in pending.items() if claims.claim(f"candidate:{i}")}
                    if not mine:
                        time.sleep(WAIT_S)  # the others' candidates are under way
                        continue
                    best = best_candidate(self.journal.candidates())
                    for candidate_id, assessment in executor.run([(c.id, c.values) for c in mine.values()]):
                        candidate = mine[candidate_id]
                        candidate.status, candidate.violation = self._status(candidate, assessment)
                        candidate.volumes, candidate.duration_s = assessment.volumes, assessment.duration_s
                        candidate.detail, candidate.view = assessment.detail, assessment.view
                        if self.journal.finish(candidate):
                            best = best_candidate([c for c in (best, candidate) if c is not None])
                            self.on_finish(candidate, best)
                        claims.release(f"candidate:{candidate_id}")
                generation += 1
            return self.journal.candidates()
        finally:
            executor.close()
            claims.close()
            self.journal.close()

    def _members(self, generation: int) -> list[Candidate]:
        return [c for c in self.journal.candidates() if c.generation == generation]

    def _claimed_generation(self, generation: int, claims: Claims) -> list[Candidate]:
        """Journal generation `generation` under its claim (waiting for another driver's)."""
        item = f"generation:{generation}"
        while not claims.claim(item):
            time.sleep(WAIT_S)
        try:
            return self._journal_generation(generation, self.journal.candidates())
        finally:
            claims.release(item)

    def _status(self, candidate: Candidate, assessment) -> tuple[str, float]:
        """The baseline is evaluated whatever it breaks, but counts as best only if it breaks nothing."""
        if candidate.generation == 0 and assessment.status == "ok":
            violation = first_violation(self.space.scene, self.space.movable_obstacles, self.experiment.constraints)
            if violation is not None:
                return f"infeasible:{violation.constraint}", violation.amount
        return assessment.status, assessment.violation


def run_to_end(experiment, scene, run_dir: Path, settings: RunSettings, on_finish=None, storage: str | None = None) -> list[Candidate]:
    """Run (or resume) the search of `experiment` with its journal in `run_dir` (or at `storage`);
    return every candidate."""
    from .run_dir import journal_url  # run_dir imports this module (it reads runs back with `Run`)

    run = Run(experiment, scene, settings, on_finish)
    Path(run_dir).mkdir(parents=True, exist_ok=True)
    run.open_journal(journal_url(run_dir, storage))
    return run.execute()


__all__ = ["Run", "RunSettings", "run_meta", "best_candidate", "run_to_end"]
