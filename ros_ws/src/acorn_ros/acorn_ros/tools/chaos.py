# Over 400 lines: one soak tool (fault plan, injection per kind, the verdict against a
# fault-free run); a tool, not part of the stack.
"""A chaos soak of the evaluation sweep: faults injected at seeded random times, then a verdict
against a fault-free run of the same seeds.

    python -m acorn_ros.tools.chaos --policy act=checkpoints/act_compact --noise normal \
        --episodes 40 --faults 10 --chaos-seed 7 --out runs/chaos

1. ``OUT/clean``: ``acorn eval`` of the plan without faults (kept and reused when it is complete).
2. ``OUT/chaos``: the same command, in rounds. While a round runs, an injector (its own
   ``random.Random(chaos_seed)``) waits 2-8 s, then does one of (``--kinds``):

   - ``kill-node``: SIGKILL of a node (sim, policy, noise, monitor or the composed loop);
   - ``stop-node``: SIGSTOP of a node for 1-15 s, then SIGCONT;
   - ``kill-worker`` / ``kill-driver``: SIGKILL of a sweep worker, or of ``acorn eval`` itself;
   - ``outside-reset``: a reset of a running stack's sim from another process (the stack's ROS
     domain read from its sim's environment), as another node in the domain could call it;
   - ``disk-full``: the disk the sweep writes to filled to the last byte for 2-8 s, then freed
     (``OUT/chaos`` is then a tmpfs of ``--disk-mb`` the soak mounts: root only);
   - ``corrupt-bag``: 4 KiB in the middle of a finished episode's MCAP overwritten with random
     bytes (bit rot after the fact).

   After ``--faults`` faults it stops injecting. A round that ends in any way but exit 0 is
   followed by the same command again (the sweep resumes: finished episodes kept, cut or
   unreadable ones moved aside and redone), until exit 0 or ``--max-rounds``; a final round
   without faults then re-reads every bag, as any resume does (a bag corrupted after the last
   round's scan is found there).
3. The verdict, written to ``OUT/verdict.md`` and ``OUT/verdict.json``: every episode of the plan
   finished once, each one's scored arrays (rewards, actions, commands, joint states,
   end-effector positions) and success equal bit for bit to the fault-free run's; no seed with
   two bags; every attempt the sweep marked invalid, with its reason; no process of the chaos
   sweep left running once a round has ended. Per fault: what first showed it and after how
   long — the next attempt the sweep marked invalid or bag it moved aside, or the round's end
   (each given to the oldest fault still waiting for one, a moved-aside bag preferably to a fault
   of an earlier round: with faults close together a time may belong to a neighbour), or nothing (a fault with no effect on any
   episode: a node stopped for less than the stall timeout, a reset between episodes).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import time
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from acorn.bag.episodes import read_finished
from acorn.evaluation.plan import bag_folder, bag_pattern
from acorn.evaluation.sweep import LEDGER
from acorn.launcher.processes import process_alive

KINDS = ("kill-node", "stop-node", "kill-worker", "kill-driver", "outside-reset", "disk-full", "corrupt-bag")
NODE_MARKERS = ("sim_bridge_node", "acorn_policy_node", "noise_injector_node", "safety_monitor_node",
                "acorn_ros.composed")
ARRAYS = ("rewards", "policy_actions", "commands", "qpos", "ee_positions")


@dataclass
class Fault:
    """One injected fault."""

    round: int
    at_s: float  # seconds into the round
    kind: str
    target: str  # what was hit (process name, bag), or why nothing was
    pid: int = 0  # the process hit (the soak's own for disk-full and corrupt-bag)
    detected_by: str = ""  # "invalid attempt", "moved aside", "round ended", or "" (no effect seen)
    detected_after_s: float | None = None


@dataclass
class Soak:
    """What one soak did and found."""

    faults: list[Fault] = field(default_factory=list)
    rounds: list[int] = field(default_factory=list)  # exit code of each round
    left_running: list[str] = field(default_factory=list)
    exit_after_s: list[float] = field(default_factory=list)  # per round: till its last process was gone


def _eval_command(args: argparse.Namespace, out: Path) -> list[str]:
    command = [str(Path(sys.executable).parent / "acorn"), "eval"]
    for policy in args.policy:
        command += ["--policy", policy]
    command += ["--noise", *args.noise, "--episodes", str(args.episodes), "--seed", str(args.seed),
                "--workers", str(args.workers), "--batch-size", str(args.batch_size), "--max-steps", str(args.max_steps),
                "--image-size", str(args.image_size[0]), str(args.image_size[1]), "--stall-timeout",
                str(args.stall_timeout), "--out", str(out), "--no-plots"]
    return command + (["--composed"] if args.composed else [])


def _descendants(pid: int) -> list[Any]:
    import psutil  # noqa: PLC0415 - a test dependency of the soak only

    try:
        return list(psutil.Process(pid).children(recursive=True))
    except psutil.NoSuchProcess:
        return []


#: How long after a round's end its processes may take to be gone (see _run_round).
LEFT_GRACE_S = 60.0


def _short(cmdline: str) -> str:
    """A process's name for the verdict: the node or module it runs, else its command's start."""
    return next((marker for marker in (*NODE_MARKERS, "spawn_main", "acorn eval") if marker in cmdline), cmdline[:60])


def _cmdline_of(pid: int) -> str:
    """A process's command line ("" once it has ended)."""
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def _victims(driver: subprocess.Popen[str], kind: str) -> list[tuple[int, str]]:
    """(pid, name) of the processes a fault of ``kind`` may hit now."""
    if kind == "kill-driver":
        return [(driver.pid, "acorn eval (driver)")]
    found = []
    for process in _descendants(driver.pid):
        line = _cmdline_of(process.pid)
        if kind == "kill-worker" and "spawn_main" in line and process.ppid() == driver.pid:
            found.append((process.pid, "worker"))
        elif kind in ("kill-node", "stop-node"):
            name = next((marker for marker in NODE_MARKERS if marker in line), None)
            if name:
                found.append((process.pid, name))
    return found


def _sim_environment(pid: int) -> dict[str, str] | None:
    """The environment of a running sim process (its ROS domain, DDS profile, RMW)."""
    try:
        raw = Path(f"/proc/{pid}/environ").read_bytes()
    except OSError:
        return None
    return dict(item.split("=", 1) for item in raw.decode(errors="replace").split("\0") if "=" in item)


#: What the outside-reset fault runs in a process of its own, in the stack's domain.
_RESET_CALL = """
import sys, rclpy
from acorn_interfaces.srv import Reset
rclpy.init()
node = rclpy.create_node("chaos_outside_reset")
client = node.create_client(Reset, sys.argv[1])
if not client.wait_for_service(timeout_sec=5.0):
    sys.exit(2)
future = client.call_async(Reset.Request(seed=Reset.Request.NEXT_SEED))
rclpy.spin_until_future_complete(node, future, timeout_sec=5.0)
sys.exit(0 if future.done() and future.result().success else 3)
"""


def _outside_reset(driver: subprocess.Popen[str], rng: random.Random, fault: Fault) -> None:
    sims = [(pid, name) for pid, name in _victims(driver, "kill-node") if name in ("sim_bridge_node", "acorn_ros.composed")]
    if not sims:
        return
    pid, name = rng.choice(sorted(sims))
    env = _sim_environment(pid)
    if env is None:
        fault.target = f"{name} (gone before the reset)"
        return
    namespace = next((word.split(":=", 1)[1] for word in _cmdline_of(pid).split() if word.startswith("__ns:=")), "/acorn")
    service = f"{namespace.rstrip('/')}/sim/reset"
    called = subprocess.run([sys.executable, "-c", _RESET_CALL, service], env=env, capture_output=True, text=True,
                            timeout=30, check=False)
    fault.pid = pid
    fault.target = f"{service} of {name} in domain {env.get('ROS_DOMAIN_ID', '0')}: " + (
        "reset" if called.returncode == 0 else f"call failed (exit {called.returncode})")


def _fill_disk(folder: Path, rng: random.Random, fault: Fault) -> None:
    """Fill the file system of ``folder`` to the last byte, hold it 2-8 s, free it."""
    fill = folder / ".chaos-fill"
    written = 0
    try:
        with fill.open("wb", buffering=0) as handle:
            for size in (1 << 20, 1 << 14, 1 << 8, 1):  # big blocks, then what still fits
                block = bytes(size)
                try:
                    while True:
                        written += handle.write(block) or 0
                except OSError:  # ENOSPC
                    continue
            hold = rng.uniform(2.0, 8.0)
            fault.pid, fault.target = os.getpid(), f"{folder} full ({written >> 20} MiB written) for {hold:.1f} s"
            time.sleep(hold)
    except OSError as error:  # the fill file itself could not be made: the disk was full already
        fault.pid, fault.target = os.getpid(), f"{folder} full already ({error.strerror})"
    finally:
        fill.unlink(missing_ok=True)


def _attempts(out: Path) -> list[dict[str, Any]]:
    """The attempts of the sweep's ledger in ``out`` (a line being written or torn is left out)."""
    ledger = out / LEDGER
    attempts = []
    for line in ledger.read_text(errors="replace").splitlines() if ledger.exists() else []:
        try:
            attempts.append(json.loads(line))
        except ValueError:
            continue
    return attempts


def _corrupt_bag(out: Path, rng: random.Random, fault: Fault) -> None:
    """Overwrite 4 KiB in the middle of a finished episode's MCAP with random bytes."""
    finished = []
    for attempt in _attempts(out):
        bag = Path(str(attempt.get("bag", "")))
        if attempt.get("valid") and bag.is_dir():
            finished += sorted(bag.glob("*.mcap"))
    if not finished:
        return
    mcap = rng.choice(finished)
    size = mcap.stat().st_size
    at = rng.randrange(size // 4, max(size // 4 + 1, 3 * size // 4))
    with mcap.open("r+b") as handle:
        handle.seek(at)
        handle.write(rng.randbytes(min(4096, size - at)))
    fault.pid, fault.target = os.getpid(), f"{mcap.parent.name}: 4 KiB at byte {at}"


def _inject(driver: subprocess.Popen[str], kind: str, rng: random.Random, round_index: int, started: float,
            out: Path) -> Fault:
    fault = Fault(round=round_index, at_s=round(time.monotonic() - started, 2), kind=kind, target="nothing to hit")
    if kind == "outside-reset":
        _outside_reset(driver, rng, fault)
        return fault
    if kind == "disk-full":
        _fill_disk(out, rng, fault)
        return fault
    if kind == "corrupt-bag":
        _corrupt_bag(out, rng, fault)
        return fault
    victims = _victims(driver, kind)
    if not victims:
        return fault
    pid, name = rng.choice(sorted(victims))
    fault.pid, fault.target = pid, name
    try:
        if kind == "stop-node":
            pause = rng.uniform(1.0, 15.0)
            fault.target = f"{name} stopped {pause:.1f} s"
            os.kill(pid, signal.SIGSTOP)
            time.sleep(pause)
            os.kill(pid, signal.SIGCONT)
        else:
            os.kill(pid, signal.SIGKILL)
    except ProcessLookupError:
        fault.target = f"{name} (gone before the signal)"
    return fault


class _Evidence:
    """What shows a fault in the sweep's folder: attempts marked invalid, bags moved aside."""

    def __init__(self, out: Path) -> None:
        self.out = out
        self.seen = self._count()

    def _count(self) -> dict[str, int]:
        invalid = sum(not attempt.get("valid") for attempt in _attempts(self.out))
        aside = self.out / "aside"
        return {"invalid attempt": invalid, "moved aside": len(list(aside.rglob("*.why.txt"))) if aside.is_dir() else 0}

    def new(self) -> list[str]:
        """What appeared since the last call, one entry per attempt or bag."""
        now = self._count()
        found = [what for what, count in now.items() for _ in range(count - self.seen[what])]
        self.seen = now
        return found


def _attribute(waiting: list[tuple[Fault, float]], evidence: list[str], now: float, round_index: int) -> None:
    """Give each piece of evidence to the oldest fault still waiting for one: a bag moved aside
    (a resume's scan) to a fault of an earlier round where one waits, an invalid attempt to one
    of this round where one waits."""
    for what in evidence:
        earlier = [item for item in waiting if item[0].round < round_index]
        current = [item for item in waiting if item[0].round == round_index]
        candidates = (earlier or current) if what == "moved aside" else (current or earlier)
        if not candidates:
            return
        fault, at = candidates[0]
        waiting.remove((fault, at))
        fault.detected_by, fault.detected_after_s = what, round(now - at, 2)


def _run_round(command: list[str], out: Path, log: Path, soak: Soak, faults_left: int, rng: random.Random,
               round_index: int, timeout_s: float, kinds: list[str], waiting: list[tuple[Fault, float]]) -> int:
    """One run of the sweep command, with faults while it runs; ``waiting``: faults not yet seen
    to have an effect (carried over: a corrupt bag is found by the next round's scan)."""
    evidence = _Evidence(out)
    with log.open("a") as handle:
        handle.write(f"\n=== round {round_index}: {' '.join(command)}\n")
        handle.flush()
        driver = subprocess.Popen(command, stdout=handle, stderr=subprocess.STDOUT, text=True, start_new_session=True)
        started = time.monotonic()
        sweep_processes = {p.pid for p in _descendants(driver.pid)}
        next_fault = started + rng.uniform(2.0, 8.0)
        while driver.poll() is None:
            sweep_processes |= {p.pid for p in _descendants(driver.pid)}
            now = time.monotonic()
            _attribute(waiting, evidence.new(), now, round_index)
            if now - started > timeout_s:
                os.killpg(driver.pid, signal.SIGKILL)
                break
            if faults_left > 0 and now >= next_fault:
                at = time.monotonic()
                fault = _inject(driver, rng.choice(kinds), rng, round_index, started, out)
                if fault.pid:  # a hit; with nothing to hit yet (a stack coming up) try again in a second
                    soak.faults.append(fault)
                    waiting.append((fault, at))
                    faults_left -= 1
                    next_fault = time.monotonic() + rng.uniform(2.0, 8.0)
                else:
                    next_fault = time.monotonic() + 1.0
            time.sleep(0.2)
        code = driver.wait()
    ended = time.monotonic()
    _attribute(waiting, evidence.new(), ended, round_index)
    if code != 0:  # the round's end shows what nothing else did (a killed driver, an aborted sweep)
        for fault, at in [item for item in waiting if item[0].round == round_index and item[0].kind in ("kill-driver", "disk-full")]:
            fault.detected_by, fault.detected_after_s = "round ended", round(ended - at, 2)
            waiting.remove((fault, at))
    # Workers die with the driver (a parent-death SIGTERM) and stop their stacks as on Ctrl-C:
    # stop_all gives each node 10 s after SIGINT and 3 s after SIGTERM before SIGKILL, one node
    # after another, so a stack may take up to 4 x 13 s to be gone; wait that long, note how long.
    names = {pid: _cmdline_of(pid) for pid in sweep_processes}
    deadline = ended + LEFT_GRACE_S
    alive = {pid for pid in sweep_processes if process_alive(pid)}
    while alive and time.monotonic() < deadline:
        time.sleep(0.2)
        alive = {pid for pid in alive if process_alive(pid)}
    soak.exit_after_s.append(round(time.monotonic() - ended, 1))
    soak.left_running += [f"round {round_index}: pid {pid} {_short(names.get(pid, ''))}" for pid in sorted(alive)]
    for pid in alive:  # do not let a leftover spoil the next round
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    return code


def _finished(out: Path, label: str, noise: str, seeds: list[int]) -> tuple[dict[int, Any], dict[int, int]]:
    """The finished record of each seed (read without moving anything) and how many bags each has."""
    records: dict[int, Any] = {}
    counts: dict[int, int] = {}
    folder = bag_folder(out, label, noise)
    for seed in seeds:
        bags = sorted(folder.glob(bag_pattern(seed))) if folder.is_dir() else []
        counts[seed] = len(bags)
        for bag in bags:
            record, _ = read_finished(bag, label=label, noise=noise, seed=seed)
            if record is not None:
                records[seed] = record
    return records, counts


def verdict(args: argparse.Namespace, clean: Path, chaos: Path, soak: Soak) -> dict[str, Any]:
    """Compare the chaos sweep's finished episodes with the fault-free run's."""
    seeds = list(range(args.seed, args.seed + args.episodes))
    missing: list[str] = []
    different: list[str] = []
    doubled: list[str] = []
    identical = 0
    for policy in args.policy:
        label = policy.split("=", 1)[0]
        for noise in args.noise:
            reference, _ = _finished(clean, label, noise, seeds)
            found, counts = _finished(chaos, label, noise, seeds)
            for seed in seeds:
                where = f"{label}/{noise}/seed {seed}"
                if counts[seed] > 1:
                    doubled.append(f"{where}: {counts[seed]} bags")
                if seed not in found:
                    missing.append(where)
                    continue
                a, b = reference[seed], found[seed]
                same = a.success == b.success and all(np.array_equal(getattr(a, n), getattr(b, n)) for n in ARRAYS)
                identical += same
                if not same:
                    different.append(where)
    attempts = _attempts(chaos)
    invalid = [a for a in attempts if not a.get("valid")]
    # Bags a resumed round found half-written (its driver was killed mid-episode) and moved aside.
    aside = sorted((chaos / "aside").rglob("*.why.txt")) if (chaos / "aside").is_dir() else []
    return {
        "episodes_planned": len(seeds) * len(args.policy) * len(args.noise), "identical": identical,
        "missing": missing, "different": different, "doubled": doubled,
        "faults": [asdict(f) for f in soak.faults], "faults_by_kind": dict(Counter(f.kind for f in soak.faults)),
        "rounds": soak.rounds, "invalid_attempts": len(invalid),
        "invalid_reasons": dict(Counter(str(a.get("reason", "")).split(";")[0].split(" (")[0][:80] for a in invalid)),
        "moved_aside": len(aside),
        "left_running": soak.left_running, "exit_after_s": soak.exit_after_s,
        "passed": not (missing or different or doubled or soak.left_running) and bool(soak.rounds)
        and soak.rounds[-1] == 0,
    }


def write_verdict(out: Path, result: dict[str, Any], command: str) -> Path:
    lines = ["# Chaos soak verdict", "", "```", command, "```", "",
             f"**{'PASSED' if result['passed'] else 'FAILED'}**: {result['identical']} of {result['episodes_planned']} "
             "planned episodes finished once and bit-identical to the fault-free run; "
             f"{len(result['missing'])} missing, {len(result['different'])} different, {len(result['doubled'])} with two "
             f"bags; {len(result['left_running'])} processes left running {LEFT_GRACE_S:.0f} s after their round ended "
             f"(the slowest round's last process was gone after {max(result['exit_after_s'], default=0.0):.1f} s); "
             f"rounds (exit codes) {result['rounds']}.", "",
             "| fault | injected | shown by an invalid attempt | a bag moved aside | the round's end | no effect seen "
             "| time to show, median (max) [s] |", "|---|---:|---:|---:|---:|---:|---:|"]
    for kind in KINDS:
        mine = [f for f in result["faults"] if f["kind"] == kind]
        by = Counter(f["detected_by"] for f in mine)
        times = sorted(f["detected_after_s"] for f in mine if f["detected_after_s"] is not None)
        shown = f"{float(np.median(times)):.1f} ({times[-1]:.1f})" if times else "—"
        lines.append(f"| {kind} | {len(mine)} | {by['invalid attempt']} | {by['moved aside']} | {by['round ended']} "
                     f"| {by['']} | {shown} |")
    lines += ["", f"Attempts the sweep marked invalid (and redid): {result['invalid_attempts']}; bags "
              f"a resumed round moved aside (half-written or unreadable, and redid): {result['moved_aside']}", "",
              "| reason | attempts |", "|---|---:|"]
    lines += [f"| {reason} | {count} |" for reason, count in sorted(result["invalid_reasons"].items())]
    lines += ["", "Faults in order:", "", "| round | at (s) | kind | target | shown by | after (s) |",
              "|---:|---:|---|---|---|---:|"]
    lines += [f"| {f['round']} | {f['at_s']} | {f['kind']} | {f['target']} | {f['detected_by'] or 'no effect seen'} "
              f"| {'' if f['detected_after_s'] is None else f['detected_after_s']} |" for f in result["faults"]]
    path = out / "verdict.md"
    path.write_text("\n".join(lines) + "\n")
    (out / "verdict.json").write_text(json.dumps(result, indent=1))
    return path


def parse(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m acorn_ros.tools.chaos", description=__doc__.split("\n\n")[0])
    parser.add_argument("--policy", action="append", required=True, metavar="LABEL=CKPT")
    parser.add_argument("--noise", nargs="+", default=["normal"])
    parser.add_argument("--episodes", type=int, required=True)
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--faults", type=int, required=True, help="faults to inject in all")
    parser.add_argument("--chaos-seed", type=int, default=0, help="seed of the fault times, kinds and victims")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--batch-size", type=int, default=10)
    parser.add_argument("--max-steps", type=int, default=400)
    parser.add_argument("--image-size", type=int, nargs=2, default=[480, 640], metavar=("H", "W"))
    parser.add_argument("--stall-timeout", type=float, default=10.0, help="the sweep's (a stopped node longer is a stall)")
    parser.add_argument("--composed", action="store_true")
    parser.add_argument("--kinds", nargs="+", choices=KINDS, default=list(KINDS), help="the faults to draw from (default all)")
    parser.add_argument("--disk-mb", type=int, default=0,
                        help="size of the tmpfs the soak mounts at OUT/chaos for disk-full faults (root only; "
                             "needed for disk-full: the soak never fills a disk it did not make)")
    parser.add_argument("--max-rounds", type=int, default=12)
    parser.add_argument("--round-timeout", type=float, default=3600.0)
    parser.add_argument("--out", type=Path, required=True)
    return parser.parse_args(argv)


def _mount_tmpfs(folder: Path, size_mb: int) -> None:
    """A tmpfs of ``size_mb`` at ``folder`` (empty, made for the soak).

    Raises:
        SystemExit: it cannot be mounted (not root, or no permission in this container).
    """
    folder.mkdir(parents=True, exist_ok=True)
    if any(folder.iterdir()):
        raise SystemExit(f"chaos: {folder} is not empty: a disk-full soak mounts a tmpfs there; give a new --out")
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size_mb}m", "tmpfs", str(folder)],
                             capture_output=True, text=True, check=False)
    if mounted.returncode != 0:
        raise SystemExit(f"chaos: cannot mount a tmpfs at {folder} for disk-full faults ({mounted.stderr.strip()}); "
                         "run as root, or leave disk-full out of --kinds")


def main(argv: list[str] | None = None) -> int:
    args = parse(argv)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    clean, chaos = out / "clean", out / "chaos"
    if "disk-full" in args.kinds and args.disk_mb <= 0:
        print("chaos: disk-full faults need --disk-mb (a tmpfs of that size for the chaos sweep)", file=sys.stderr)
        return 2
    reference = _eval_command(args, clean)
    print(f"chaos: fault-free run into {clean}", flush=True)
    with (out / "clean.log").open("a") as handle:
        if subprocess.run(reference, stdout=handle, stderr=subprocess.STDOUT, check=False).returncode != 0:
            print(f"chaos: the fault-free run did not finish every episode (see {out / 'clean.log'})", file=sys.stderr)
            return 1
    mounted = "disk-full" in args.kinds
    if mounted:
        _mount_tmpfs(chaos, args.disk_mb)
    try:
        rng = random.Random(args.chaos_seed)
        soak = Soak()
        command = _eval_command(args, chaos)
        waiting: list[tuple[Fault, float]] = []
        while len(soak.rounds) < args.max_rounds:
            left = args.faults - len(soak.faults)
            code = _run_round(command, chaos, out / "chaos.log", soak, left, rng, len(soak.rounds), args.round_timeout,
                              args.kinds, waiting)
            soak.rounds.append(code)
            print(f"chaos: round {len(soak.rounds) - 1} ended with exit {code}; {len(soak.faults)} faults so far", flush=True)
            if code == 0:  # every episode finished (faults not yet injected are reported as not injected)
                break
        if soak.rounds and soak.rounds[-1] == 0:
            # A last round without faults re-reads every bag, as any resume does, and redoes what it finds bad.
            code = _run_round(command, chaos, out / "chaos.log", soak, 0, rng, len(soak.rounds), args.round_timeout,
                              args.kinds, waiting)
            soak.rounds.append(code)
            print(f"chaos: final round without faults ended with exit {code}", flush=True)
        result = verdict(args, clean, chaos, soak)
        if (chaos / LEDGER).exists():  # the tmpfs goes with the soak; its ledger stays beside the verdict
            (out / f"chaos-{LEDGER}").write_bytes((chaos / LEDGER).read_bytes())
    finally:
        if mounted:
            subprocess.run(["umount", "--lazy", str(chaos)], capture_output=True, check=False)
    path = write_verdict(out, result, "python -m acorn_ros.tools.chaos " + " ".join(sys.argv[1:] if argv is None else argv))
    print(path.read_text())
    return 0 if result["passed"] else 1


if __name__ == "__main__":
    sys.exit(main())
