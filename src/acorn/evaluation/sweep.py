# Over 400 lines: the sweep driver read top to bottom (claim the folder, scan what is done, plan,
# dispatch with progress, collect, report), each step a named function.
"""``acorn eval``'s driver: plan, skip what is finished, run the rest, verify the bags, report.

1. Lock ``--out`` (one sweep writes a folder at a time), check the plan against ``sweep.json``
   (a resumed sweep must load the same checkpoints at the same image size, mode, step limit and
   references; noise levels and episodes may grow).
2. Read the bags already there (:mod:`acorn.evaluation.resume`): finished episodes are skipped,
   half-written ones moved aside.
3. Cut what is left into tasks (:mod:`acorn.evaluation.plan`) and run them on a backend
   (:mod:`acorn.evaluation.backends`), printing every episode as it ends.
4. As each task returns: unpack bags that came back as bytes, check every bag of an episode the
   stack called valid with the bag reader (a missing or incomplete bag makes it invalid), move the
   bags of invalid episodes aside, append every attempt to ``episodes.jsonl``. An episode whose
   recording failed (full disk) or whose bag is not whole is already invalid from the stack
   (the launcher's bag check): it is marked and the sweep goes on with the next
   (each new episode checks the free space first, so a full disk fails them quickly).
5. Score every finished episode of the plan and write ``report/``.

A filesystem error writing the sweep folder ends the sweep with one line
(:class:`~acorn.errors.OutputError`), never a traceback; the same command resumes it.
"""

from __future__ import annotations

import dataclasses
import fcntl
import json
import os
import sys
import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from acorn import exit_codes
from acorn.bag.episodes import read_finished
from acorn.errors import BagError, ConfigError, OutputError
from acorn.evaluation.archives import extract_archive
from acorn.evaluation.ledger import append_lines
from acorn.evaluation.plan import (
    DEFAULT_BATCH_SIZE,
    PolicyEntry,
    Task,
    bag_folder,
    check_plan,
    effective_batch_size,
    plan_tasks,
    sweep_seeds,
)
from acorn.evaluation.resume import move_aside, scan_condition
from acorn.evaluation.worker import TOKEN_FILE, TaskResult, TaskRunner, WorkerOptions
from acorn.launcher.config import RunConfig
from acorn.launcher.processes import sigterm_as_keyboard_interrupt
from acorn.safety.records import EpisodeRecord

EXIT_OK, EXIT_INVALID, EXIT_INTERRUPTED = exit_codes.OK, exit_codes.INVALID, exit_codes.INTERRUPTED
MANIFEST = "sweep.json"
LEDGER = "episodes.jsonl"
#: Settings a resumed sweep must share with the one that wrote the folder.
FIXED_KEYS = ("policies", "image_size", "mode", "max_steps", "references", "policy_contents")


def checkpoint_contents(checkpoint: str) -> str:
    """SHA-256 over a checkpoint folder's files (names and bytes), or the spec itself ("expert").

    The manifest keeps it so that a checkpoint replaced under the same path (a retrained
    ``checkpoints/acorn_compact``) is not scored with the old one's finished episodes.
    """
    import hashlib

    folder = Path(checkpoint)
    if not folder.is_dir():
        return checkpoint
    digest = hashlib.sha256()
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        digest.update(str(path.relative_to(folder)).encode() + b"\0")
        with path.open("rb") as handle:
            for block in iter(lambda: handle.read(1 << 20), b""):
                digest.update(block)
    return digest.hexdigest()


@dataclass(frozen=True)
class SweepConfig:
    """One ``acorn eval`` invocation (see ``acorn eval --help`` for each field).

    ``stack``: what every episode's stack shares (image size, mode, step limit, references,
    timeouts), as the run configuration of ``acorn run`` holds it and validates it; its
    policy, noise and seeds are the sweep's own fields.
    """

    out: Path
    policies: tuple[PolicyEntry, ...]
    noises: tuple[str, ...]
    episodes: int
    seed: int = 0
    workers: int = 1
    batch_size: int = DEFAULT_BATCH_SIZE
    backend: str = "local"
    address: str = ""
    stack: RunConfig = field(default_factory=RunConfig)
    transfer: str = "auto"  # ray only: shared | bytes | auto
    plots: bool = True

    def __post_init__(self) -> None:
        check_plan(self.policies, self.noises, self.episodes, self.seed)
        if self.workers < 1:
            raise ConfigError(f"--workers must be >= 1, got {self.workers}")
        if self.backend not in ("local", "ray"):
            raise ConfigError(f"--backend must be local or ray, got {self.backend!r}")
        if self.backend == "ray" and not self.address:
            raise ConfigError("--backend ray needs --address HOST:PORT of a running Ray head (or 'auto')")
        if self.transfer not in ("shared", "bytes", "auto"):
            raise ConfigError(f"--ray-transfer must be shared, bytes or auto, got {self.transfer!r}")

    @property
    def seeds(self) -> tuple[int, ...]:
        return sweep_seeds(self.episodes, self.seed)

    def fixed(self) -> dict[str, Any]:
        """The settings every run into one ``--out`` must share (JSON-ready)."""
        return {
            "policies": {p.label: p.checkpoint for p in self.policies},
            "policy_contents": {p.label: checkpoint_contents(p.checkpoint) for p in self.policies},
            "image_size": list(self.stack.image_size),
            "mode": self.stack.mode,
            "max_steps": self.stack.max_steps,
            "references": str(Path(self.stack.references).resolve()) if self.stack.references else None,
        }


@contextmanager
def locked(out: Path) -> Iterator[None]:
    """Hold ``out/.lock`` (flock) for the block; refuse when another sweep holds it."""
    out.mkdir(parents=True, exist_ok=True)
    fd = os.open(out / ".lock", os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ConfigError(f"another acorn eval is writing {out}; wait for it or use another --out") from None
        yield
    finally:
        os.close(fd)


def check_manifest(out: Path, config: SweepConfig) -> dict[str, Any]:
    """Load ``sweep.json`` (if any) and refuse a plan that disagrees with it; return it updated."""
    path = out / MANIFEST
    manifest: dict[str, Any] = {}
    if path.is_file():
        try:
            manifest = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as error:
            raise ConfigError(f"{path} is unreadable ({error}); fix or remove it, or use another --out") from None
        fixed = config.fixed()
        before = manifest.get("fixed", {})
        differences = []
        for key in FIXED_KEYS:
            if key == "policies":
                for label, checkpoint in fixed["policies"].items():
                    if label in before.get("policies", {}) and before["policies"][label] != checkpoint:
                        differences.append(f"policy {label}: {before['policies'][label]} then, {checkpoint} now")
            elif key == "policy_contents":  # older manifests lack it: nothing to compare
                for label, contents in fixed["policy_contents"].items():
                    if before.get(key, {}).get(label, contents) != contents:
                        differences.append(f"policy {label}: the checkpoint's files changed since its episodes ran")
            elif key in before and before[key] != fixed[key]:
                differences.append(f"{key}: {before[key]} then, {fixed[key]} now")
        if differences:
            raise ConfigError(
                f"{out} holds a sweep with other settings (" + "; ".join(differences) +
                "); its bags would not be comparable: use another --out"
            )
        for name in ("policies", "policy_contents"):
            merged = dict(before.get(name, {}))
            merged.update(fixed[name])
            fixed[name] = merged
        manifest["fixed"] = fixed
    else:
        manifest = {"fixed": config.fixed()}
    return manifest


@dataclass
class _Run:
    """The driver's state while tasks come back."""

    config: SweepConfig
    out_stream: TextIO
    total: int
    done: dict[tuple[str, str], dict[int, EpisodeRecord]]
    attempts: list[dict[str, Any]] = field(default_factory=list)
    stack_up_s: list[float] = field(default_factory=list)
    finished: int = 0
    last_result_at: float = 0.0
    run_id: str = ""

    def say(self, text: str) -> None:
        print(text, file=self.out_stream, flush=True)

    def on_progress(self, outcome: dict[str, Any]) -> None:
        self.finished += 1
        result = ("success" if outcome["success"] else "fail") if outcome["valid"] else "INVALID"
        rate = outcome["steps"] / outcome["wall_time_s"] if outcome.get("wall_time_s") else 0.0
        self.say(f"[{self.finished}/{self.total}] {outcome['policy']} {outcome['noise']} seed {outcome['seed']}: "
                 f"{result}, reward {outcome['max_reward']}, {outcome['steps']} steps, {rate:.1f} steps/s"
                 + (f" ({outcome['reason']})" if outcome.get("reason") else "")
                 + (f"; {outcome['pause']}" if outcome.get("pause") else ""))

    def on_result(self, task: Task, result: TaskResult) -> None:
        out = self.config.out
        label, noise = task.policy.label, task.noise
        folder = bag_folder(out, label, noise)
        folder.mkdir(parents=True, exist_ok=True)
        self.stack_up_s.extend(result.stack_up_s)
        for seed, data in result.bag_tars.items():  # bags that came back as bytes
            try:
                names = extract_archive(data, folder)  # refuses links, absolute paths and '..' on every Python
            except BagError as error:
                for entry in result.outcomes:
                    if entry["seed"] == seed:
                        entry.update(valid=False, reason=str(error))
                continue
            for entry in result.outcomes:
                if entry["seed"] == seed and names:
                    entry["bag"] = str(folder / names[0])
        for entry in result.outcomes:
            seed = entry["seed"]
            bag = Path(entry["bag"]) if entry.get("bag") else None
            if entry["valid"]:
                if bag is None or not bag.exists():
                    entry.update(valid=False,
                                 reason=f"the stack ended the episode but no bag of seed {seed} came back")
                else:
                    record, why = read_finished(bag, label=label, noise=noise, seed=seed)
                    if record is None:
                        entry.update(valid=False, reason=f"bag {bag.name} {why}")
                    else:
                        self.done[(label, noise)][seed] = record
            if not entry["valid"] and bag is not None and bag.exists():
                moved = move_aside(bag, out, label=label, noise=noise, reason=entry["reason"])
                entry["bag"] = str(moved.target)
            entry["run"] = self.run_id
            entry["transfer"] = result.transfer
            self.attempts.append(entry)
            if not entry["valid"]:
                self.say(f"invalid: {label} {noise} seed {seed}: {entry['reason']} (not scored)")
        append_lines(out / LEDGER, result.outcomes)  # each line whole or not at all (a full disk)
        if result.error:
            self.say(f"task {task.name}: {result.error.splitlines()[0]}")
        self.last_result_at = time.monotonic()


def _dispatch(tasks: list[Task], options: WorkerOptions, config: SweepConfig, run: _Run, runner: TaskRunner) -> None:
    if tasks and config.backend == "local":
        from acorn.evaluation.backends import run_local

        run_local(tasks, options, runner=runner, workers=config.workers, on_result=run.on_result,
                  on_progress=run.on_progress)
    elif tasks:
        from acorn.evaluation.backends import run_ray

        run_ray(tasks, options, runner=runner, address=config.address, workers=config.workers,
                on_result=run.on_result, on_progress=run.on_progress)


def run_sweep(config: SweepConfig, *, runner: TaskRunner, command: str, out_stream: TextIO | None = None) -> int:
    """Run (or resume) the sweep and write its report; returns the exit code (module docstring).

    ``runner`` runs each task (``acorn eval``: the ROS package's task runner).
    Progress goes to ``out_stream`` (``sys.stdout`` at call time by default).

    Raises:
        OutputError: the sweep folder could not be written (a full disk: the ledger, a bag moved
            aside, the manifest); what was written stays and the same command resumes.
    """
    try:
        return _run_sweep(config, runner=runner, command=command, out_stream=out_stream)
    except OSError as error:
        where = error.filename or config.out
        raise OutputError(
            f"cannot write {where}: {error.strerror or error}; free space (or fix permissions) under {config.out} "
            "and run the same command again to resume (finished episodes are kept)"
        ) from None


def _run_sweep(config: SweepConfig, *, runner: TaskRunner, command: str, out_stream: TextIO | None) -> int:
    out_stream = sys.stdout if out_stream is None else out_stream
    out = Path(config.out)
    with locked(out):
        manifest = _claim(out, config)
        done, pending = _scan(out, config, out_stream)
        skipped = sum(len(d) for d in done.values())
        batch = effective_batch_size(sum(len(seeds) for seeds in pending.values()), config.workers, config.batch_size)
        tasks = plan_tasks(config.policies, config.noises, pending, batch)
        total = sum(len(t.seeds) for t in tasks)
        run = _Run(config, out_stream, total, done, run_id=time.strftime("%Y%m%dT%H%M%S"))
        run.say(f"acorn eval: {len(config.policies)} policies x {len(config.noises)} noise levels x {config.episodes} "
                f"episodes (seeds {config.seed}..{config.seed + config.episodes - 1}); {skipped} finished already, "
                f"{total} to run in {len(tasks)} tasks on {config.workers} {config.backend} worker(s)")
        started = time.monotonic()
        run.last_result_at = started
        try:
            with sigterm_as_keyboard_interrupt():
                _dispatch(tasks, _worker_options(out, config, manifest["token"]), config, run, runner)
        except KeyboardInterrupt:
            run.say("acorn eval: interrupted; every stack was stopped. Run the same command again to resume "
                    "(finished episodes are kept, half-written bags are redone).")
            return EXIT_INTERRUPTED
        throughput = _throughput(run, run.last_result_at - started, skipped)
        records, invalid = _results(config, done, run)
        return _report(out, config, manifest, run, command, throughput, records, invalid)


def _claim(out: Path, config: SweepConfig) -> dict[str, Any]:
    """The sweep folder's manifest (checked against ``config``), with this sweep's token written."""
    manifest = check_manifest(out, config)
    manifest["token"] = manifest.get("token") or uuid.uuid4().hex
    (out / TOKEN_FILE).write_text(manifest["token"] + "\n")
    (out / MANIFEST).write_text(json.dumps(manifest, indent=1))
    return manifest


def _scan(out: Path, config: SweepConfig, out_stream: TextIO
          ) -> tuple[dict[tuple[str, str], dict[int, EpisodeRecord]], dict[tuple[str, str], list[int]]]:
    """Per (policy, noise): the episodes finished already (whole bags) and the seeds to run; a
    half-written bag is moved aside (said on ``out_stream``)."""
    done: dict[tuple[str, str], dict[int, EpisodeRecord]] = {}
    pending: dict[tuple[str, str], list[int]] = {}
    for policy in config.policies:
        for noise in config.noises:
            state = scan_condition(out, policy.label, noise, config.seeds)
            for moved in state.moved:
                print(f"moved aside {moved.source} -> {moved.target}: {moved.reason}", file=out_stream, flush=True)
            done[(policy.label, noise)] = state.done
            pending[(policy.label, noise)] = state.pending(config.seeds)
    return done, pending


def _worker_options(out: Path, config: SweepConfig, token: str) -> WorkerOptions:
    """What every task gets: the stack configuration (references resolved; local stacks share this
    machine's cores, Ray places tasks on machines it knows) and where to write."""
    stack = dataclasses.replace(
        config.stack,
        references=Path(config.stack.references).resolve() if config.stack.references else None,
        cpu_threads=max(1, (os.cpu_count() or 1) // config.workers) if config.backend == "local" else None,
    )
    return WorkerOptions(
        out=out.resolve(), stack=stack, token=token,
        transfer="shared" if config.backend == "local" else config.transfer,  # type: ignore[arg-type]
    )


def _throughput(run: _Run, wall: float, skipped: int) -> dict[str, Any]:
    """Control steps per second through the full stack over this run's valid episodes."""
    if not run.attempts:
        return {}
    valid = [a for a in run.attempts if a["valid"]]
    steps = sum(int(a["steps"]) for a in valid)
    rates = [a["steps"] / a["wall_time_s"] for a in valid if a.get("wall_time_s")]
    return {
        "steps": steps, "wall_s": wall, "steps_per_s": steps / wall if wall > 0 else 0.0,
        "episodes": len(run.attempts), "episodes_valid": len(valid), "episodes_skipped": skipped,
        "episode_steps_per_s": sum(rates) / len(rates) if rates else 0.0,
        "stacks": len(run.stack_up_s),
        "stack_up_s_mean": sum(run.stack_up_s) / len(run.stack_up_s) if run.stack_up_s else 0.0,
    }


def _results(config: SweepConfig, done: dict[tuple[str, str], dict[int, EpisodeRecord]], run: _Run
             ) -> tuple[list[EpisodeRecord], list[dict[str, Any]]]:
    """Every planned episode: its record when finished, else why not (the last attempt's reason)."""
    records: list[EpisodeRecord] = []
    invalid: list[dict[str, Any]] = []
    last_attempt = {(a["policy"], a["noise"], a["seed"]): a for a in run.attempts}
    for policy in config.policies:
        for noise in config.noises:
            finished = done[(policy.label, noise)]
            for seed in config.seeds:
                if seed in finished:
                    records.append(finished[seed])
                else:
                    attempt = last_attempt.get((policy.label, noise, seed))
                    reason = attempt["reason"] if attempt else "not run"
                    invalid.append({"policy": policy.label, "noise": noise, "seed": seed, "reason": reason})
    return records, invalid


def _report(out: Path, config: SweepConfig, manifest: dict[str, Any], run: _Run, command: str,
            throughput: dict[str, Any], records: list[EpisodeRecord], invalid: list[dict[str, Any]]) -> int:
    """The manifest's last run and the report (Table I ...); the exit code."""
    from acorn.evaluation.machine import describe_machine
    from acorn.evaluation.report import write_report

    sweep = {
        "policies": manifest["fixed"]["policies"], "noises": list(config.noises), "episodes": config.episodes,
        "seeds": f"{config.seed}..{config.seed + config.episodes - 1}", "batch_size": config.batch_size,
        "workers": config.workers, "backend": config.backend, "address": config.address,
        "image_size": f"{config.stack.image_size[0]}x{config.stack.image_size[1]}", "mode": config.stack.mode,
        "max_steps": config.stack.max_steps, "references": manifest["fixed"]["references"],
        "throughput": throughput,
    }
    manifest["last_run"] = {"command": command, "run": run.run_id, **sweep}
    (out / MANIFEST).write_text(json.dumps(manifest, indent=1))
    references = None
    if config.stack.references is not None:
        from acorn.data.references import TrainingReferences

        references = TrainingReferences.load(config.stack.references)
    labels = [p.label for p in config.policies]
    files = write_report(out / "report", records, policies=labels, noises=list(config.noises),
                         references=references, command=command, machine=describe_machine(), sweep=sweep,
                         invalid=invalid, plots=config.plots)
    if throughput:
        run.say(f"throughput: {throughput['steps']} steps in {throughput['wall_s']:.1f} s = "
                f"{throughput['steps_per_s']:.1f} steps/s (full stack, recording on, {config.workers} worker(s))")
    run.say(f"{len(records)} episodes scored, {len(invalid)} invalid; report: {files['report.md']}")
    return EXIT_OK if not invalid else EXIT_INVALID
