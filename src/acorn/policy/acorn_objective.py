"""The ACORN objective, one function per equation of the paper.

Paper sections "Contrastive Sample Generation via Dual Perturbation" and "ACT-ACORN Objective
Function":

    L_ACT-ACORN = L_Huber + lambda_KL * L_KLD + lambda_c(L_b) * L_Contrast,
    L_b = L_Huber + lambda_KL * L_KLD   (detached).

Tensors: predictions, targets and negatives are *normalised* action chunks ``(B, k, A)``
(MEAN_STD, as the regression targets); ``is_pad`` ``(B, k)`` marks steps past an episode's end.

Choices the paper leaves open, made here:

* Huber is averaged as LeRobot averages its L1: padded elements are zeroed and the mean is
  over all ``B * k * A`` elements, so "act" and "acorn" regression terms share one scale.
* The contrastive distance is the Euclidean norm over the action dimensions *per time step*;
  the hinge is applied per step and averaged over non-padded steps of the batch. (A single
  norm over the whole chunk would let one bad step hide among many good ones.)
* Negatives are built in raw action units (the paper's equation acts on physical actions,
  and a relative scaling of a normalised value would not be a relative scaling of the joint)
  and then normalised like the targets by the caller.
* lambda_c is evaluated on the detached batch baseline loss, so it scales the contrastive
  gradient and carries none itself.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import torch
from torch import Tensor

from acorn.policy.configuration_act import CONTRASTIVE_AVERAGES, CONTRASTIVE_DISTANCES, ETA_DRAWS

if TYPE_CHECKING:
    from acorn.policy.configuration_act import ACTConfig

CURRICULUM_LOW = 1e-3
CURRICULUM_HIGH = 1.0


def huber_loss(
    prediction: Tensor,
    target: Tensor,
    delta: float,
    is_pad: Tensor | None = None,
    joint_weights: Tensor | None = None,
) -> Tensor:
    """Eq. (huber): 0.5 r^2 if |r| <= delta else delta |r| - 0.5 delta^2, r = a_hat - a_gt.

    Args:
        prediction, target: ``(B, k, A)`` normalised chunks.
        delta: the threshold (paper: 0.124), in normalised action units.
        is_pad: ``(B, k)``; padded steps contribute zero.
        joint_weights: ``(A,)`` per-joint weights (joint priority), or None for all ones.

    Returns:
        0-d tensor, the mean over all ``B * k * A`` elements (LeRobot's L1 reduction).
    """
    residual = (prediction - target).abs()  # (B, k, A)
    quadratic = 0.5 * residual.pow(2)
    linear = delta * residual - 0.5 * delta * delta
    per_element = torch.where(residual <= delta, quadratic, linear)  # (B, k, A)
    if joint_weights is not None:
        per_element = per_element * joint_weights
    if is_pad is not None:
        per_element = per_element * ~is_pad.unsqueeze(-1)
    return per_element.mean()


def kl_divergence(mu: Tensor, log_sigma_x2: Tensor) -> Tensor:
    """KL(N(mu, sigma^2) || N(0, I)) of the CVAE posterior, summed over latent dims, batch-mean.

    ``-0.5 * sum(1 + log sigma^2 - mu^2 - sigma^2)``; ``mu``, ``log_sigma_x2`` ``(B, L)``
    (``log_sigma_x2`` is log sigma^2, LeRobot's naming). Returns a 0-d tensor.
    """
    return (-0.5 * (1 + log_sigma_x2 - mu.pow(2) - log_sigma_x2.exp())).sum(-1).mean()


def dual_perturbation_negatives(
    action: Tensor,
    sigmas: Sequence[float],
    micro_std: float,
    *,
    eta_draw: str = "per_dimension",
    generator: torch.Generator | None = None,
) -> Tensor:
    """Negative chunks a^- = (1 + eta * sigma) (.) a_gt + epsilon ("Dual Perturbation").

    * Correlated scaling: eta ~ N(0, 1) drawn once per sample and action dimension
      (``eta_draw="per_dimension"``) or once per sample (``"per_sample"``, a scalar scaling of
      the whole chunk), shared by every time step ("correlated scaling that maintains temporal
      consistency"); sigma drawn per sample, uniformly from ``sigmas`` (paper: 0.04, 0.06,
      0.08).
    * Independent perturbation: epsilon ~ N(0, micro_std^2 I) per element (paper: 1e-5).

    Args:
        action: ``(B, k, A)`` ground-truth chunk, raw or normalised (the caller's choice of
            space, ``ACTConfig.negative_space``).
        generator: torch RNG for reproducible negatives (None: the global RNG).

    Returns:
        ``(B, k, A)`` negatives in the space of ``action``.
    """
    if eta_draw not in ETA_DRAWS:
        raise ValueError(f"eta_draw must be {' or '.join(ETA_DRAWS)}, got {eta_draw!r}")
    batch, _, dims = action.shape
    device, dtype = action.device, action.dtype
    sigma_set = torch.tensor(list(sigmas), dtype=dtype)
    choice = torch.randint(len(sigma_set), (batch,), generator=generator)  # (B,)
    sigma = sigma_set[choice].to(device).view(batch, 1, 1)  # (B, 1, 1)
    eta = torch.randn((batch, 1, dims if eta_draw == "per_dimension" else 1),
                      generator=generator, dtype=dtype).to(device)  # (B, 1, A) or (B, 1, 1)
    epsilon = torch.randn(action.shape, generator=generator, dtype=dtype).to(device) * micro_std  # (B, k, A)
    return (1 + eta * sigma) * action + epsilon


def _step_norm(difference: Tensor, joint_weights: Tensor | None) -> Tensor:
    """Per-step (optionally joint-weighted) Euclidean norm ``(B, k, A) -> (B, k)``."""
    weighted = difference if joint_weights is None else difference * joint_weights.sqrt()
    norm: Tensor = torch.linalg.vector_norm(weighted, dim=-1)
    return norm


def contrastive_hinge_loss(
    prediction: Tensor,
    positive: Tensor,
    negative: Tensor,
    margin: float,
    is_pad: Tensor | None = None,
    joint_weights: Tensor | None = None,
    *,
    distance: str = "step",
    average: str = "steps",
) -> Tensor:
    """Eq. (contrastive): max(0, ||a+ - a_hat||_2 - ||a- - a_hat||_2 + alpha).

    ``distance="step"``: the norm is over the action dimensions of each time step (with
    ``joint_weights`` w: ``sqrt(sum_j w_j d_j^2)``); the hinge is taken per step and averaged
    over the non-padded steps of the batch. ``"chunk"``: one norm over every non-padded element
    of a sample's chunk, one hinge per sample, averaged over the batch. ``average="elements"``
    (with ``"step"``) divides the summed per-step hinges by the non-padded steps times the action
    dims, the count Huber and L1 are averaged over, instead of by the steps.

    Args:
        prediction, positive, negative: ``(B, k, A)`` normalised chunks (a_hat, a+ = a_gt, a-).
        margin: alpha (paper: 0.01), in normalised action units.
        is_pad: ``(B, k)``; padded steps are left out of the average.

    Returns:
        0-d tensor (zero when every step is padded).
    """
    if distance not in CONTRASTIVE_DISTANCES:
        raise ValueError(f"distance must be {' or '.join(CONTRASTIVE_DISTANCES)}, got {distance!r}")
    if average not in CONTRASTIVE_AVERAGES:
        raise ValueError(f"average must be {' or '.join(CONTRASTIVE_AVERAGES)}, got {average!r}")
    per_step_divisor = prediction.shape[-1] if average == "elements" else 1
    if distance == "chunk":
        keep = prediction.new_ones(prediction.shape[:2]) if is_pad is None else (~is_pad).to(prediction.dtype)  # (B, k)
        positive_sq = _step_norm(positive - prediction, joint_weights).pow(2) * keep  # (B, k)
        negative_sq = _step_norm(negative - prediction, joint_weights).pow(2) * keep  # (B, k)
        per_sample = positive_sq.sum(-1).sqrt() - negative_sq.sum(-1).sqrt() + margin  # (B,)
        return torch.clamp(per_sample, min=0.0).mean()
    positive_distance = _step_norm(positive - prediction, joint_weights)  # (B, k)
    negative_distance = _step_norm(negative - prediction, joint_weights)  # (B, k)
    hinge = torch.clamp(positive_distance - negative_distance + margin, min=0.0)  # (B, k)
    if is_pad is None:
        return hinge.mean() / per_step_divisor
    valid = (~is_pad).to(hinge.dtype)  # (B, k)
    return (hinge * valid).sum() / valid.sum().clamp(min=1.0) / per_step_divisor


def curriculum_weight(baseline_loss: Tensor | float, k: float) -> Tensor:
    """lambda_c(L_b), the curriculum weight of the contrastive term.

        lambda_c = 1e-3                                    if L_b > 1
                 = 1 - 0.999 (1 - exp(-k (L_b - 1e-3)))    if 1e-3 <= L_b <= 1
                 = 1                                       if L_b < 1e-3

    Continuous at 1e-3 (value 1). At 1 the middle branch gives 1e-3 + 0.999 exp(-0.999 k),
    which for the paper's k = 15 is 3e-7 above the outer branch (for k = 5: 6.7e-3): the
    paper's formula is not exactly continuous there, and is kept as written.
    ``baseline_loss`` is detached; returns a 0-d tensor.
    """
    lb = torch.as_tensor(baseline_loss, dtype=torch.float32).detach()
    middle = 1 - 0.999 * (1 - torch.exp(-k * (lb - CURRICULUM_LOW)))
    return torch.where(
        lb > CURRICULUM_HIGH,
        torch.full_like(lb, CURRICULUM_LOW),
        torch.where(lb < CURRICULUM_LOW, torch.ones_like(lb), middle),
    )


def joint_priority_weights(config: ACTConfig) -> Tensor | None:
    """Per-joint weights ``(A,)`` from the config's (high, secondary, gripper) triple, or None.

    Groups in gym-aloha's joint order: high = shoulder, elbow, forearm roll of each arm;
    secondary = waist, wrist angle, wrist rotate; gripper = the two grippers.
    """
    if not config.use_joint_priority:
        return None
    from acorn.safety.joints import JOINT_GROUPS
    from acorn.sim.constants import GRIPPER_INDICES

    groups = (JOINT_GROUPS["high_priority"], JOINT_GROUPS["secondary"], GRIPPER_INDICES)  # the paper's groups, as TDL's
    weights = torch.ones(config.action_dim)
    for group, value in zip(groups, config.joint_priority_weights, strict=True):
        weights[list(group)] = value
    return weights


def acorn_loss(
    prediction: Tensor,
    target: Tensor,
    negative: Tensor,
    is_pad: Tensor,
    kld: Tensor,
    *,
    huber_delta: float,
    kl_weight: float,
    margin: float,
    curriculum_k: float,
    joint_weights: Tensor | None = None,
    use_contrastive: bool = True,
    distance: str = "step",
    average: str = "steps",
) -> dict[str, Tensor]:
    """Eq. (composite): L = L_Huber + lambda_KL L_KLD + lambda_c(L_b) L_Contrast.

    ``use_contrastive=False`` drops the contrastive term from the loss (its value is still
    computed and logged), leaving Huber + KL: the objective's parts measured one by one.

    Returns a dict with ``loss`` (differentiable) and the components ``huber_loss``,
    ``kld_loss``, ``baseline_loss`` (L_b), ``lambda_c``, ``contrastive_loss``.
    """
    if joint_weights is not None:
        joint_weights = joint_weights.to(prediction.device, prediction.dtype)
    huber = huber_loss(prediction, target, huber_delta, is_pad, joint_weights)
    baseline = huber + kl_weight * kld
    weight = curriculum_weight(baseline.detach(), curriculum_k).to(prediction.device)
    contrast = contrastive_hinge_loss(prediction, target, negative, margin, is_pad, joint_weights, distance=distance,
                                      average=average)
    loss = baseline + weight * contrast if use_contrastive else baseline
    return {
        "loss": loss,
        "huber_loss": huber,
        "kld_loss": kld,
        "baseline_loss": baseline,
        "lambda_c": weight,
        "contrastive_loss": contrast,
    }


def curriculum_curve(k: float, points: int = 400, high: float = 10.0) -> tuple[list[float], list[float]]:
    """(L_b, lambda_c) samples on a log grid 1e-4..``high``, for the paper's Fig. 2 plot."""
    import math

    span = math.log10(max(high, 1e-3)) + 4
    xs = [10 ** (-4 + span * i / (points - 1)) for i in range(points)]
    ys = [float(curriculum_weight(x, k)) for x in xs]
    return xs, ys


__all__ = [
    "acorn_loss",
    "contrastive_hinge_loss",
    "curriculum_curve",
    "curriculum_weight",
    "dual_perturbation_negatives",
    "huber_loss",
    "joint_priority_weights",
    "kl_divergence",
]
