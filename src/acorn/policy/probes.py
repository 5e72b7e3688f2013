"""What a trained ACT gets wrong on held-out frames, and what each ACORN term pushes it towards.

``python -m acorn.policy.probes --policy P [--policy Q ...] --data DATASET`` prints, per policy
and per joint, on held-out chunks (the training split's validation episodes of ``--seed``):

* ``err_post`` -- mean |a_hat - a| (normalised units) with the CVAE latent from the encoder
  (mu, no sampling noise): what training and the validation loss see;
* ``err_prior`` -- the same with the latent at zero, as the deployed policy runs;
* ``err_prior_raw`` -- the prior error in raw units (rad, gripper units), and by episode phase;
* ``neg_offset`` -- the median |a- - a+| of the dual-perturbation negatives (normalised units),
  built in raw and in normalised space;
* the gradients of the Huber term and of the lambda_c-weighted hinge with respect to the
  prediction: their norm per joint and the cosine between them, and how often the hinge is on.

Used to find why ACORN fine-tuning lowers a converged policy's success
(``docs/results/acorn_measurement/README.md``); writes ``--json`` for the report.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch

from acorn.policy import acorn_objective as objective
from acorn.policy.configuration_act import ACTION_KEY
from acorn.policy.modeling_act import ACTPolicy
from acorn.policy.training import _validation_mode

PHASES = 4


def _masked_mean_abs(diff: torch.Tensor, keep: torch.Tensor) -> torch.Tensor:
    """``(B, k, A)``, ``(B, k)`` -> ``(A,)`` mean |diff| over kept steps."""
    weights = keep.unsqueeze(-1).to(diff.dtype)  # (B, k, 1)
    return (diff.abs() * weights).sum((0, 1)) / weights.sum((0, 1)).clamp(min=1.0)


def _predict(policy: ACTPolicy, norm: dict[str, torch.Tensor], *, posterior: bool) -> tuple[torch.Tensor, Any]:
    """Normalised chunk with the encoder's mean latent (posterior) or the zero latent (prior)."""
    if posterior:
        _validation_mode(policy)  # the CVAE encoder runs, dropout is off: what validation sees
        zeros = torch.zeros(norm[ACTION_KEY].shape[0], policy.config.latent_dim)
        posterior_out: tuple[torch.Tensor, Any] = policy.model(norm, latent_noise=zeros)
        return posterior_out
    policy.eval()
    prior_out: tuple[torch.Tensor, Any] = policy.model({k: v for k, v in norm.items() if k not in (ACTION_KEY, "action_is_pad")})
    return prior_out


def _phase(samples: Any, index: int) -> int:
    episode = int(samples._episode_of[index])
    return min(PHASES - 1, int(samples._step_of[index]) * PHASES // int(samples.dataset.episodes[episode].length))


def probe_policy(policy: ACTPolicy, samples: Any, indices: np.ndarray, *, batch_size: int = 16,
                 seed: int = 0) -> dict[str, Any]:
    """The measurements listed in the module docstring, over ``samples[indices]``."""
    config = policy.config
    dims = config.action_dim
    sums: dict[str, torch.Tensor] = {k: torch.zeros(dims) for k in
                                     ("err_post", "err_prior", "err_prior_raw", "grad_huber_sq", "grad_hinge_sq")}
    phase_err = torch.zeros(PHASES, dims)
    phase_count = torch.zeros(PHASES)
    phase_active = torch.zeros(PHASES)
    phase_steps = torch.zeros(PHASES)
    horizon_active = torch.zeros(PHASES)  # by position in the chunk, in quarters
    horizon_steps = torch.zeros(PHASES)
    offsets: dict[str, list[np.ndarray]] = {"raw": [], "normalized": []}
    dots = norms_h = norms_c = 0.0
    active = steps = 0
    kl_total = 0.0
    batches = 0
    std = policy.stats[ACTION_KEY]["std"]
    generator = torch.Generator().manual_seed(seed)
    for start in range(0, len(indices), batch_size):
        part = indices[start:start + batch_size]
        items = [samples[int(i)] for i in part]
        batch = {key: torch.stack([item[key] for item in items]) for key in items[0]}
        norm = policy.normalize_inputs(batch)
        norm[ACTION_KEY] = policy.normalize(ACTION_KEY, batch[ACTION_KEY])  # (B, k, A)
        keep = ~batch["action_is_pad"]  # (B, k)
        with torch.no_grad():
            prior, _ = _predict(policy, norm, posterior=False)
        posterior, (mu, log_sigma_x2) = _predict(policy, norm, posterior=True)
        posterior = posterior.detach().requires_grad_(True)  # (B, k, A)
        target = norm[ACTION_KEY]
        sums["err_post"] += _masked_mean_abs(posterior.detach() - target, keep)
        sums["err_prior"] += _masked_mean_abs(prior - target, keep)
        sums["err_prior_raw"] += _masked_mean_abs((prior - target) * std, keep)
        kl_total += float(objective.kl_divergence(mu, log_sigma_x2).detach()) if mu is not None else 0.0
        phases = [_phase(samples, int(i)) for i in part]  # episode quarter of each sample's frame
        for item_index, phase in enumerate(phases):
            phase_err[phase] += ((prior[item_index] - target[item_index]).abs() * std)[keep[item_index]].mean(0)
            phase_count[phase] += 1
        # negatives in both readings, and the gradients at the posterior prediction (training's)
        raw_neg = policy.normalize(ACTION_KEY, objective.dual_perturbation_negatives(
            batch[ACTION_KEY], config.negative_sigmas, config.micro_perturbation_std,
            eta_draw=config.negative_eta, generator=generator))
        norm_neg = objective.dual_perturbation_negatives(
            target, config.negative_sigmas, config.micro_perturbation_std, eta_draw=config.negative_eta,
            generator=generator)
        for name, negative in (("raw", raw_neg), ("normalized", norm_neg)):
            offsets[name].append((negative - target).abs()[keep].numpy())
        negative = raw_neg if config.negative_space == "raw" else norm_neg
        huber = objective.huber_loss(posterior, target, config.huber_delta, batch["action_is_pad"])
        baseline = huber.detach() + config.kl_weight * (float(objective.kl_divergence(mu, log_sigma_x2).detach())
                                                        if mu is not None else 0.0)
        weight = objective.curriculum_weight(baseline, config.curriculum_k)
        hinge = weight * objective.contrastive_hinge_loss(
            posterior, target, negative, config.contrastive_margin, batch["action_is_pad"],
            distance=config.contrastive_distance, average=config.contrastive_average)
        grad_h = torch.autograd.grad(huber, posterior, retain_graph=True)[0]  # (B, k, A)
        grad_c = torch.autograd.grad(hinge, posterior)[0] if hinge.requires_grad else torch.zeros_like(grad_h)
        sums["grad_huber_sq"] += grad_h.pow(2).sum((0, 1))
        sums["grad_hinge_sq"] += grad_c.pow(2).sum((0, 1))
        dots += float((grad_h * grad_c).sum())
        norms_h += float(grad_h.pow(2).sum())
        norms_c += float(grad_c.pow(2).sum())
        with torch.no_grad():
            d_pos = torch.linalg.vector_norm(target - posterior, dim=-1) * keep  # (B, k)
            d_neg = torch.linalg.vector_norm(negative - posterior, dim=-1) * keep
            if config.contrastive_distance == "chunk":  # one hinge per sample: all its steps on or off
                d_pos = d_pos.pow(2).sum(-1, keepdim=True).sqrt().expand_as(d_neg)
                d_neg = d_neg.pow(2).sum(-1, keepdim=True).sqrt().expand_as(d_pos)
            on = ((d_pos - d_neg + config.contrastive_margin) > 0) & keep
        active += int(on.sum())
        steps += int(keep.sum())
        quarter = torch.arange(on.shape[1]) * PHASES // on.shape[1]  # (k,)
        for q in range(PHASES):
            horizon_active[q] += float(on[:, quarter == q].sum())
            horizon_steps[q] += float(keep[:, quarter == q].sum())
        for item_index, phase in enumerate(phases):
            phase_active[phase] += float(on[item_index].sum())
            phase_steps[phase] += float(keep[item_index].sum())
        batches += 1
    result = {
        "samples": int(len(indices)),
        "kl": kl_total / batches,
        "err_post": (sums["err_post"] / batches).tolist(),
        "err_prior": (sums["err_prior"] / batches).tolist(),
        "err_prior_raw": (sums["err_prior_raw"] / batches).tolist(),
        "err_prior_raw_by_phase": (phase_err / phase_count.clamp(min=1).unsqueeze(-1)).tolist(),
        "neg_offset_median": {k: np.median(np.concatenate(v), axis=0).tolist() for k, v in offsets.items()},
        "grad_huber_norm": sums["grad_huber_sq"].sqrt().tolist(),
        "grad_hinge_norm": sums["grad_hinge_sq"].sqrt().tolist(),
        "grad_cosine": dots / max(1e-30, (norms_h * norms_c) ** 0.5),
        "grad_ratio": (norms_c / max(norms_h, 1e-30)) ** 0.5,
        "hinge_active_fraction": active / max(steps, 1),
        "hinge_active_by_phase": (phase_active / phase_steps.clamp(min=1)).tolist(),
        "hinge_active_by_chunk_quarter": (horizon_active / horizon_steps.clamp(min=1)).tolist(),
    }
    return result


def _format(name: str, result: dict[str, Any]) -> str:
    from acorn.sim.constants import JOINT_NAMES

    lines = [f"## {name}: {result['samples']} held-out chunks, KL {result['kl']:.4g}, hinge on "
             f"{100 * result['hinge_active_fraction']:.1f} % of steps, |grad hinge| / |grad Huber| "
             f"{result['grad_ratio']:.2f}, cosine {result['grad_cosine']:+.3f}",
             "| joint | err_post | err_prior | prior/post | err_prior raw | neg offset raw | neg offset norm "
             "| grad Huber | grad hinge |", "|---|" + "---:|" * 8]
    for j, joint in enumerate(JOINT_NAMES):
        lines.append(
            f"| {joint} | {result['err_post'][j]:.4f} | {result['err_prior'][j]:.4f} | "
            f"{result['err_prior'][j] / max(result['err_post'][j], 1e-12):.2f} | {result['err_prior_raw'][j]:.4f} | "
            f"{result['neg_offset_median']['raw'][j]:.3f} | {result['neg_offset_median']['normalized'][j]:.3f} | "
            f"{result['grad_huber_norm'][j]:.2e} | {result['grad_hinge_norm'][j]:.2e} |")
    phases = result["err_prior_raw_by_phase"]
    lines.append("prior error (raw, mean over joints) by episode phase: "
                 + ", ".join(f"Q{i + 1} {float(np.mean(p)):.4f}" for i, p in enumerate(phases)))
    lines.append("hinge on (% of steps) by episode phase: " + ", ".join(
        f"Q{i + 1} {100 * v:.1f}" for i, v in enumerate(result["hinge_active_by_phase"]))
        + "; by position in the chunk: " + ", ".join(
        f"Q{i + 1} {100 * v:.1f}" for i, v in enumerate(result["hinge_active_by_chunk_quarter"])))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    from acorn.commands.train import _overrides
    from acorn.policy.checkpoint import load_act_policy
    from acorn.policy.training import open_dataset, split_episodes

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--policy", action="append", required=True, metavar="[NAME=]CKPT")
    parser.add_argument("--data", required=True, type=Path)
    parser.add_argument("--seed", type=int, default=1, help="training seed whose validation split is probed")
    parser.add_argument("--samples", type=int, default=256)
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        help="objective fields for the gradient probe (e.g. negative_space=normalized)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    data = open_dataset(args.data)
    _, val = split_episodes(data.num_episodes, 0.1, args.seed)
    results: dict[str, Any] = {}
    for spec in args.policy:
        name, _, path = spec.rpartition("=")
        overrides = _overrides(args.set)
        policy = load_act_policy(path, objective="acorn", **overrides).float()
        samples = data.make_samples(val, policy.config.chunk_size, policy.config.image_size)
        rng = np.random.default_rng(args.seed)
        indices = np.sort(rng.choice(len(samples), size=min(args.samples, len(samples)), replace=False))
        results[name or path] = probe_policy(policy, samples, indices, seed=args.seed)
        print(_format(name or path, results[name or path]), flush=True)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
