"""Safety monitor per-step cost (KD-tree vs brute-force numpy) and recorder MB/s, in one run.

Monitor part: one :meth:`OnlineSafetyMonitor.step` (AM-J and AM-E nearest neighbours by its
compiled :class:`~acorn.safety.monitor.ExactNearestIndex`, the TDL band test, the jump) per query
against ``--references`` rows (default 20 000, the size of a 50-episode x 400-step dataset), next
to the same two searches plus band test by scipy's ``cKDTree.query`` and by brute-force numpy.
References come from ``--references FILE`` (rows repeated or cut to the count) or, by default,
synthetic demonstration-like trajectories (random walks of 400 steps, like the expert's smooth
joint paths); queries are reference rows plus N(0, 0.05) noise, as a policy near the data gives.
Every monitor answer is checked against brute force: bit-equal distances and equal indices
(1e-12 where numba is absent and the monitor falls back to cKDTree). Wall (perf_counter) and
CPU (thread_time) percentiles come from the same steps; wall - cpu is time the OS gave to other
processes. Brute force allocates two (rows, 14) temporaries per query; where glibc
returns them to the OS each time (heap trimming, seen in this benchmark's process) it
pays page faults too: ~4.0 ms instead of ~2.2 ms p50 on the project machine with 20 000 rows
(``MALLOC_TRIM_THRESHOLD_=128000000 MALLOC_MMAP_THRESHOLD_=64000000`` gives the lower figure).

Recorder part: :func:`acorn.bag.throughput.measure_recorder` per image option (the bag
package's measurement), skipped with ``--skip-recorder``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from acorn.errors import ConfigError

#: Target p99 of one monitor step [ms] (issue "safety_monitor_node", Benchmark).
TARGET_P99_MS = 0.2


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--references", type=Path, default=None,
                        help="references file to use (default: synthetic trajectories)")
    parser.add_argument("--rows", type=int, default=20_000, help="reference rows (default 20000)")
    parser.add_argument("--queries", type=int, default=2_000, help="monitor steps timed (default 2000)")
    parser.add_argument("--brute-queries", type=int, default=300,
                        help="brute-force steps timed (default 300; each is ~rows x 20 flops)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the synthetic data and queries")
    parser.add_argument("--skip-recorder", action="store_true", help="time only the monitor")


def _references(args: argparse.Namespace):  # type: ignore[no-untyped-def]
    from acorn.safety import TrainingReferences  # noqa: PLC0415

    rng = np.random.default_rng(args.seed)
    if args.references is not None:
        loaded = TrainingReferences.load(args.references)
        rows = np.resize(np.arange(loaded.actions.shape[0]), args.rows)
        ee_rows = np.resize(np.arange(loaded.ee_positions.shape[0]), args.rows)
        return TrainingReferences(actions=loaded.actions[rows], ee_positions=loaded.ee_positions[ee_rows],
                                  band_mean=loaded.band_mean, band_std=loaded.band_std,
                                  band_low=loaded.band_low, band_high=loaded.band_high), "file " + str(args.references)
    episodes = max(1, args.rows // 400)
    actions = [np.cumsum(rng.normal(0.0, 0.02, (400, 14)), axis=0) for _ in range(episodes)]
    ee = [0.3 + np.cumsum(rng.normal(0.0, 0.003, (400, 6)), axis=0) for _ in range(episodes)]
    refs = TrainingReferences.from_episodes(actions, ee)
    refs = TrainingReferences(actions=refs.actions[: args.rows], ee_positions=refs.ee_positions[: args.rows],
                              band_mean=refs.band_mean, band_std=refs.band_std,
                              band_low=refs.band_low, band_high=refs.band_high)
    return refs, f"synthetic ({episodes} random-walk trajectories of 400 steps)"


def _percentiles(samples: list[float]) -> tuple[float, float, float]:
    values = np.asarray(samples) * 1e3  # [ms]
    return float(np.percentile(values, 50)), float(np.percentile(values, 99)), float(values.mean())


def run(args: argparse.Namespace) -> int:
    from acorn.safety import OnlineSafetyMonitor, brute_force_nearest  # noqa: PLC0415

    if args.rows < 1 or args.queries < 10 or args.brute_queries < 10:
        raise ConfigError("--rows must be >= 1 and --queries, --brute-queries >= 10")
    references, source = _references(args)
    rng = np.random.default_rng(args.seed + 1)
    picks = rng.integers(0, references.actions.shape[0], args.queries)
    actions = references.actions[picks] + rng.normal(0.0, 0.05, (args.queries, 14))  # (Q, 14)
    ee = references.ee_positions[picks] + rng.normal(0.0, 0.01, (args.queries, 6))  # (Q, 6)

    start = time.perf_counter()
    monitor = OnlineSafetyMonitor(references)  # builds the exact indices (and loads the kernel)
    build_s = time.perf_counter() - start
    compiled = monitor._action_index.compiled  # noqa: SLF001 - which search the monitor runs
    kd_times: list[float] = []
    kd_cpu: list[float] = []
    kd_terms = []
    for q in range(args.queries):
        t0, c0 = time.perf_counter(), time.thread_time()
        kd_terms.append(monitor.step(actions[q], ee[q], q % 400))
        c1, t1 = time.thread_time(), time.perf_counter()
        kd_times.append(t1 - t0)
        kd_cpu.append(c1 - c0)

    action_tree, ee_tree = references.action_tree, references.ee_tree
    tree_times: list[float] = []
    tree_cpu: list[float] = []
    for q in range(args.queries):
        t0, c0 = time.perf_counter(), time.thread_time()
        action_tree.query(actions[q])
        ee_tree.query(ee[q])
        low, high = references.band_at(q % 400)
        _outside = (actions[q] < low) | (actions[q] > high)
        tree_cpu.append(time.thread_time() - c0)
        tree_times.append(time.perf_counter() - t0)

    brute_times: list[float] = []
    brute_cpu: list[float] = []
    mismatches = 0
    tolerance = 0.0 if compiled else 1e-12
    for q in range(args.brute_queries):
        t0, c0 = time.perf_counter(), time.thread_time()
        d_j, i_j = brute_force_nearest(references.actions, actions[q])
        d_e, i_e = brute_force_nearest(references.ee_positions, ee[q])
        low, high = references.band_at(q % 400)
        _outside = (actions[q] < low) | (actions[q] > high)
        brute_cpu.append(time.thread_time() - c0)
        brute_times.append(time.perf_counter() - t0)
        terms = kd_terms[q]
        if (abs(d_j[0] - terms.am_j_step) > tolerance or abs(d_e[0] - terms.am_e_step) > tolerance
                or i_j[0] != terms.nearest_action_index or i_e[0] != terms.nearest_ee_index):
            mismatches += 1

    kd, kd_c = _percentiles(kd_times), _percentiles(kd_cpu)
    tree, tree_c = _percentiles(tree_times), _percentiles(tree_cpu)
    brute, brute_c = _percentiles(brute_times), _percentiles(brute_cpu)
    name = "monitor (numba)" if compiled else "monitor (cKDTree)"
    print(f"safety monitor step, {references.actions.shape[0]} action / "
          f"{references.ee_positions.shape[0]} EE references ({source}); exact indices built in "
          f"{build_s * 1e3:.1f} ms")
    print(f"{'method':<20}{'steps':>7}{'wall p50':>10}{'wall p99':>10}{'cpu p50':>10}{'cpu p99':>10}  [ms]")
    for label, count, wall, cpu in ((name, args.queries, kd, kd_c),
                                    ("cKDTree.query", args.queries, tree, tree_c),
                                    ("brute-force numpy", args.brute_queries, brute, brute_c)):
        print(f"{label:<20}{count:>7}{wall[0]:>10.3f}{wall[1]:>10.3f}{cpu[0]:>10.3f}{cpu[1]:>10.3f}")
    verdict = "meets" if kd[1] <= TARGET_P99_MS else "misses"
    print(f"speed-up vs brute force: wall p50 x{brute[0] / kd[0]:.1f}, cpu p50 x{brute_c[0] / kd_c[0]:.1f}, "
          f"cpu p99 x{brute_c[1] / kd_c[1]:.1f} (cKDTree.query: cpu p50 x{brute_c[0] / tree_c[0]:.1f})")
    print(f"monitor wall p99 {kd[1]:.3f} ms {verdict} the {TARGET_P99_MS} ms target (cpu p99 "
          f"{kd_c[1]:.3f} ms); monitor = brute force on {args.brute_queries - mismatches}/"
          f"{args.brute_queries} steps ({'bit-equal' if compiled else 'to 1e-12'}, same indices)")
    status = 0 if mismatches == 0 else 1

    if not args.skip_recorder:
        try:
            from acorn.bag.throughput import IMAGE_OPTIONS, format_table, measure_recorder  # noqa: PLC0415
        except ImportError as error:  # the recorder measurement is the bag package's
            print(f"recorder: not measured ({error})")
        else:
            print()
            print("recorder (one synthetic 400-step episode per image option, acorn.bag.throughput)")
            print(format_table([measure_recorder(option) for option in IMAGE_OPTIONS]))
    return status
