"""ACT chunk-inference latency (p50/p95) and training steps/s, paper and compact configs, one run.

Inference: ``predict_action_chunk`` on one observation (batch 1, no gradients, z = 0), what a
policy node does when its queue runs out. Training: one full optimisation step (forward with
the CVAE encoder, backward, fused AdamW) on a synthetic batch of the config's batch size and the
objective chosen. Weights are random (timing does not depend on their values).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--configs", default="paper,compact", help="comma-separated presets (default paper,compact)")
    parser.add_argument("--objective", choices=("act", "acorn"), default="acorn", help="training objective timed")
    parser.add_argument("--inference-runs", type=int, default=20, help="timed inferences per config (default 20)")
    parser.add_argument("--train-steps", type=int, default=5, help="timed training steps per config (default 5)")
    parser.add_argument("--warmup", type=int, default=2, help="untimed runs first (default 2)")
    parser.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's choice)")
    parser.add_argument("--device", default="cpu", help="torch device (default cpu)")
    parser.add_argument("--paper-batch-size", type=int, default=None,
                        help="training batch timed for the paper config (default: 32 on CUDA, 4 on CPU, where "
                             "batch 32 at 480x640 needs more memory than a small machine has; samples/s is "
                             "printed so the two compare)")


def _stats() -> dict[str, dict[str, np.ndarray]]:
    return {
        "observation.state": {"mean": np.zeros(14, np.float32), "std": np.ones(14, np.float32)},
        "action": {"mean": np.zeros(14, np.float32), "std": np.ones(14, np.float32)},
        "observation.images.top": {"mean": np.full((3, 1, 1), 0.5, np.float32), "std": np.full((3, 1, 1), 0.25, np.float32)},
    }


def _percentile(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q))


def run(args: argparse.Namespace) -> int:
    import torch

    from acorn.policy.configuration_act import ACTConfig
    from acorn.policy.modeling_act import ACTPolicy
    from acorn.policy.training import build_optimizer

    if args.threads is not None:
        torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    def sync() -> None:
        if device.type == "cuda":
            torch.cuda.synchronize()
    print(f"device={device} torch={torch.__version__} threads={torch.get_num_threads()} objective={args.objective}")
    results = {}
    for name in [c.strip() for c in args.configs.split(",") if c.strip()]:
        config = ACTConfig.preset(name, objective=args.objective)
        torch.manual_seed(0)
        policy = ACTPolicy(config, _stats()).to(device)  # type: ignore[arg-type]  # numpy statistics are accepted
        h, w = config.image_size
        gen = torch.Generator().manual_seed(0)
        obs = {"observation.state": torch.randn(1, 14, generator=gen).to(device),
               "observation.images.top": torch.rand(1, 3, h, w, generator=gen).to(device)}
        latencies = []
        for i in range(args.warmup + args.inference_runs):
            sync()
            start = time.perf_counter()
            policy.predict_action_chunk(obs)
            sync()
            if i >= args.warmup:
                latencies.append(time.perf_counter() - start)
        b = config.batch_size
        if name == "paper":
            b = args.paper_batch_size or (32 if device.type == "cuda" else 4)
        batch = {"observation.state": torch.randn(b, 14, generator=gen).to(device),
                 "observation.images.top": torch.rand(b, 3, h, w, generator=gen).to(device),
                 "action": torch.randn(b, config.chunk_size, 14, generator=gen).to(device),
                 "action_is_pad": torch.zeros(b, config.chunk_size, dtype=torch.bool).to(device)}
        optimizer = build_optimizer(policy)
        policy.train()
        step_times = []
        for i in range(args.warmup + args.train_steps):
            sync()
            start = time.perf_counter()
            loss, _ = policy(batch)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            sync()
            if i >= args.warmup:
                step_times.append(time.perf_counter() - start)
        step_s = statistics.median(step_times)
        params = sum(t.numel() for t in policy.model.state_dict().values())
        results[name] = (latencies, step_s)
        print(f"{name:8s} image={h}x{w} d_model={config.dim_model} chunk={config.chunk_size} batch={b} "
              f"params={params / 1e6:.2f}M | chunk inference p50={_percentile(latencies, 50) * 1e3:.1f} ms "
              f"p95={_percentile(latencies, 95) * 1e3:.1f} ms | training {1 / step_s:.3f} steps/s "
              f"({b / step_s:.1f} samples/s, median step {step_s:.3f} s)", flush=True)
        del policy, optimizer
    if "paper" in results and "compact" in results:
        paper_lat, paper_step = results["paper"]
        compact_lat, compact_step = results["compact"]
        print(f"ratio paper/compact: inference p50 x{_percentile(paper_lat, 50) / _percentile(compact_lat, 50):.1f}, "
              f"training step time x{paper_step / compact_step:.1f}")
    return 0
