"""The ACORN objective's equations against hand-computed values."""

from __future__ import annotations

import math

import pytest
import torch

from acorn.policy import acorn_objective as obj
from acorn.policy.configuration_act import ACTConfig


def test_huber_is_quadratic_inside_and_linear_outside_delta() -> None:
    prediction = torch.tensor([[[0.1, 1.0]]])  # (1, 1, 2)
    target = torch.zeros(1, 1, 2)
    delta = 0.124
    expected = (0.5 * 0.1**2 + (delta * 1.0 - 0.5 * delta**2)) / 2
    assert obj.huber_loss(prediction, target, delta).item() == pytest.approx(expected, rel=1e-6)


def test_huber_equals_torch_huber_with_same_delta() -> None:
    gen = torch.Generator().manual_seed(0)
    a, b = torch.randn(4, 5, 14, generator=gen), torch.randn(4, 5, 14, generator=gen)
    torch.testing.assert_close(obj.huber_loss(a, b, 0.124), torch.nn.functional.huber_loss(a, b, delta=0.124))


def test_huber_zeroes_padded_steps_and_averages_over_all_elements() -> None:
    prediction = torch.tensor([[[0.1], [5.0]]])  # (1, 2, 1)
    is_pad = torch.tensor([[False, True]])
    assert obj.huber_loss(prediction, torch.zeros_like(prediction), 0.124, is_pad).item() == pytest.approx(
        0.5 * 0.01 / 2, rel=1e-6
    )


def test_kl_divergence_of_hand_values() -> None:
    mu = torch.tensor([[1.0, 0.0], [0.0, 0.0]])
    log_var = torch.tensor([[0.0, math.log(2.0)], [0.0, 0.0]])
    # sample 0: 0.5*(1) + 0.5*(2 - 1 - ln 2) ; sample 1: 0
    expected = (0.5 + 0.5 * (2 - 1 - math.log(2.0))) / 2
    assert obj.kl_divergence(mu, log_var).item() == pytest.approx(expected, rel=1e-6)


def test_contrastive_hinge_of_hand_values_per_step() -> None:
    prediction = torch.zeros(1, 2, 2)
    positive = torch.tensor([[[3.0, 4.0], [0.0, 0.0]]])  # distances 5, 0
    negative = torch.tensor([[[0.0, 1.0], [0.0, 2.0]]])  # distances 1, 2
    # step 0: max(0, 5 - 1 + 0.01) = 4.01; step 1: max(0, 0 - 2 + 0.01) = 0
    assert obj.contrastive_hinge_loss(prediction, positive, negative, 0.01).item() == pytest.approx(4.01 / 2, rel=1e-6)


def test_contrastive_hinge_leaves_padded_steps_out_of_the_average() -> None:
    prediction = torch.zeros(1, 2, 2)
    positive = torch.tensor([[[3.0, 4.0], [9.0, 0.0]]])
    negative = torch.zeros(1, 2, 2)
    is_pad = torch.tensor([[False, True]])
    assert obj.contrastive_hinge_loss(prediction, positive, negative, 0.01, is_pad).item() == pytest.approx(5.01, rel=1e-6)


def test_contrastive_hinge_is_margin_when_positive_and_negative_coincide() -> None:
    a = torch.randn(2, 3, 14, generator=torch.Generator().manual_seed(1))
    assert obj.contrastive_hinge_loss(a, a, a, 0.01).item() == pytest.approx(0.01, rel=1e-6)


def test_curriculum_weight_of_each_branch() -> None:
    k = 15.0
    assert obj.curriculum_weight(2.0, k).item() == pytest.approx(1e-3)
    assert obj.curriculum_weight(1e-4, k).item() == 1.0
    lb = 0.1
    assert obj.curriculum_weight(lb, k).item() == pytest.approx(1 - 0.999 * (1 - math.exp(-k * (lb - 1e-3))), rel=1e-6)


def test_curriculum_weight_is_continuous_at_lower_breakpoint() -> None:
    below = obj.curriculum_weight(1e-3 - 1e-9, 15.0).item()
    above = obj.curriculum_weight(1e-3 + 1e-9, 15.0).item()
    assert abs(below - above) < 1e-6 and below == 1.0


def test_curriculum_weight_is_continuous_at_upper_breakpoint_for_paper_k() -> None:
    below = obj.curriculum_weight(1.0, 15.0).item()
    above = obj.curriculum_weight(1.0 + 1e-7, 15.0).item()
    # The paper's middle branch gives 1e-3 + 0.999 e^(-0.999 k) at L_b = 1: 3e-7 above 1e-3.
    assert abs(below - above) < 1e-6


def test_curriculum_weight_decreases_monotonically_with_baseline_loss() -> None:
    values = obj.curriculum_weight(torch.logspace(-4, 1, 200), 15.0)
    assert torch.all(values[1:] <= values[:-1])


def test_curriculum_weight_carries_no_gradient() -> None:
    lb = torch.tensor(0.5, requires_grad=True)
    assert not obj.curriculum_weight(lb * 2, 15.0).requires_grad


def test_negatives_share_one_scale_per_sample_and_dimension_across_time() -> None:
    action = torch.full((64, 10, 14), 2.0)
    negatives = obj.dual_perturbation_negatives(action, (0.04, 0.06, 0.08), 0.0,
                                                generator=torch.Generator().manual_seed(0))
    assert torch.equal(negatives, negatives[:, :1].expand_as(negatives))
    assert not torch.equal(negatives[:, :, 0], negatives[:, :, 1])


def test_negative_scale_statistics_match_sigma_set() -> None:
    action = torch.ones(20000, 1, 14)
    negatives = obj.dual_perturbation_negatives(action, (0.04, 0.06, 0.08), 0.0,
                                                generator=torch.Generator().manual_seed(0))
    beta = negatives - 1.0  # = eta * sigma, (N, 1, 14)
    # E[beta] = 0; Var[beta] = E[sigma^2] = (0.04^2 + 0.06^2 + 0.08^2) / 3
    assert beta.mean().item() == pytest.approx(0.0, abs=5e-4)
    assert beta.var().item() == pytest.approx((0.04**2 + 0.06**2 + 0.08**2) / 3, rel=0.02)
    per_sample_std = beta[:, 0, :].std(dim=1)  # one sigma per sample
    assert per_sample_std.median().item() == pytest.approx(0.06, rel=0.15)


def test_negative_micro_perturbation_has_delta_std() -> None:
    action = torch.zeros(500, 20, 14)
    negatives = obj.dual_perturbation_negatives(action, (0.04,), 1e-5, generator=torch.Generator().manual_seed(0))
    assert negatives.std().item() == pytest.approx(1e-5, rel=0.02)
    assert negatives.mean().item() == pytest.approx(0.0, abs=1e-7)


def test_negatives_are_reproducible_with_a_seeded_generator() -> None:
    action = torch.randn(4, 5, 14, generator=torch.Generator().manual_seed(3))
    one = obj.dual_perturbation_negatives(action, (0.04, 0.06), 1e-5, generator=torch.Generator().manual_seed(7))
    two = obj.dual_perturbation_negatives(action, (0.04, 0.06), 1e-5, generator=torch.Generator().manual_seed(7))
    assert torch.equal(one, two)


def test_acorn_loss_composes_terms_with_curriculum_weight() -> None:
    gen = torch.Generator().manual_seed(0)
    pred, target, neg = (torch.randn(2, 4, 14, generator=gen) * 0.1 for _ in range(3))
    is_pad = torch.zeros(2, 4, dtype=torch.bool)
    kld = torch.tensor(0.02)
    terms = obj.acorn_loss(pred, target, neg, is_pad, kld, huber_delta=0.124, kl_weight=10.0, margin=0.01,
                           curriculum_k=15.0)
    baseline = obj.huber_loss(pred, target, 0.124) + 10.0 * kld
    lam = obj.curriculum_weight(baseline, 15.0)
    contrast = obj.contrastive_hinge_loss(pred, target, neg, 0.01)
    torch.testing.assert_close(terms["loss"], baseline + lam * contrast)
    torch.testing.assert_close(terms["lambda_c"], lam)


def test_joint_priority_weights_follow_groups_and_are_off_by_default() -> None:
    assert obj.joint_priority_weights(ACTConfig.compact()) is None
    weights = obj.joint_priority_weights(ACTConfig.compact(use_joint_priority=True,
                                                           joint_priority_weights=(2.0, 1.0, 0.5)))
    assert weights is not None
    assert weights[[1, 2, 3, 8, 9, 10]].eq(2.0).all()
    assert weights[[0, 4, 5, 7, 11, 12]].eq(1.0).all()
    assert weights[[6, 13]].eq(0.5).all()


def test_weighted_contrastive_norm_uses_sqrt_of_weighted_squares() -> None:
    prediction = torch.zeros(1, 1, 2)
    positive = torch.tensor([[[1.0, 1.0]]])
    negative = torch.zeros(1, 1, 2)
    weights = torch.tensor([4.0, 0.0])
    # ||pos||_w = sqrt(4*1 + 0) = 2; ||neg|| = 0; hinge = 2 + 0.01
    assert obj.contrastive_hinge_loss(prediction, positive, negative, 0.01, joint_weights=weights).item() == (
        pytest.approx(2.01, rel=1e-6)
    )


def test_per_sample_eta_scales_every_dimension_of_a_sample_alike() -> None:
    action = torch.full((32, 5, 14), 2.0)
    negatives = obj.dual_perturbation_negatives(action, (0.04, 0.06, 0.08), 0.0, eta_draw="per_sample",
                                                generator=torch.Generator().manual_seed(0))
    assert torch.equal(negatives, negatives[:, :1, :1].expand_as(negatives))
    assert not torch.equal(negatives[0], negatives[1])


def test_unknown_eta_draw_is_refused() -> None:
    with pytest.raises(ValueError, match="per_dimension or per_sample"):
        obj.dual_perturbation_negatives(torch.ones(1, 1, 14), (0.04,), 0.0, eta_draw="per_joint")


def test_chunk_distance_takes_one_norm_over_the_unpadded_chunk() -> None:
    prediction = torch.zeros(1, 3, 2)
    positive = torch.tensor([[[3.0, 0.0], [0.0, 4.0], [9.0, 9.0]]])  # last step padded
    negative = torch.zeros(1, 3, 2)
    is_pad = torch.tensor([[False, False, True]])
    # ||pos||_chunk = sqrt(9 + 16) = 5 over the two kept steps; ||neg|| = 0; hinge = 5 + 0.01
    value = obj.contrastive_hinge_loss(prediction, positive, negative, 0.01, is_pad, distance="chunk")
    assert value.item() == pytest.approx(5.01, rel=1e-6)
    # per step: (3 + 4 + 2 * 0.01) / 2 over the kept steps
    assert obj.contrastive_hinge_loss(prediction, positive, negative, 0.01, is_pad).item() == pytest.approx(3.51)


def test_contrastive_switch_off_leaves_huber_plus_kl_and_still_logs_the_hinge() -> None:
    gen = torch.Generator().manual_seed(1)
    pred, target, neg = (torch.randn(2, 4, 14, generator=gen) for _ in range(3))
    pred.requires_grad_(True)
    is_pad = torch.zeros(2, 4, dtype=torch.bool)
    kld = torch.tensor(0.02)
    terms = obj.acorn_loss(pred, target, neg, is_pad, kld, huber_delta=0.124, kl_weight=10.0, margin=0.01,
                           curriculum_k=15.0, use_contrastive=False)
    torch.testing.assert_close(terms["loss"], obj.huber_loss(pred, target, 0.124) + 10.0 * kld)
    assert terms["contrastive_loss"].item() > 0.0


def test_normalized_negative_space_scales_the_normalised_chunk() -> None:
    from acorn.policy.modeling_act import ACTPolicy

    stats = {
        "observation.state": {"mean": torch.zeros(14), "std": torch.ones(14)},
        "observation.images.top": {"mean": torch.zeros(3, 1, 1), "std": torch.ones(3, 1, 1)},
        "action": {"mean": torch.full((14,), 5.0), "std": torch.full((14,), 0.5)},
    }
    config = ACTConfig.compact(objective="acorn", image_size=(32, 32), chunk_size=4, n_action_steps=4,
                               dim_model=16, n_heads=2, dim_feedforward=16, latent_dim=4)
    batch = {
        "observation.state": torch.zeros(2, 14), "observation.images.top": torch.zeros(2, 3, 32, 32),
        "action": torch.full((2, 4, 14), 5.5), "action_is_pad": torch.zeros(2, 4, dtype=torch.bool),
    }
    logs = {}
    for space in ("raw", "normalized"):
        torch.manual_seed(0)
        policy = ACTPolicy(ACTConfig.from_dict({**config.to_dict(), "negative_space": space}), stats)
        torch.manual_seed(0)
        _, logs[space] = policy(batch, generator=torch.Generator().manual_seed(3))
    # raw 5.5 scaled by (1 + b) moves 5.5 b raw = 11 b normalised; the normalised 1.0 moves b:
    # the same draws, different offsets, so the hinge differs while the regression terms agree
    assert logs["raw"]["huber_loss"] == pytest.approx(logs["normalized"]["huber_loss"])
    assert logs["raw"]["contrastive_loss"] != pytest.approx(logs["normalized"]["contrastive_loss"])


def test_unknown_negative_space_is_refused() -> None:
    from acorn.errors import ConfigError

    with pytest.raises(ConfigError, match="negative_space must be one of raw, normalized"):
        ACTConfig.compact(negative_space="joint")


def test_element_average_divides_the_step_hinge_by_the_action_dims() -> None:
    gen = torch.Generator().manual_seed(2)
    pred, pos, neg = (torch.randn(3, 5, 14, generator=gen) for _ in range(3))
    is_pad = torch.zeros(3, 5, dtype=torch.bool)
    is_pad[0, 3:] = True
    per_step = obj.contrastive_hinge_loss(pred, pos, neg, 0.5, is_pad)
    per_element = obj.contrastive_hinge_loss(pred, pos, neg, 0.5, is_pad, average="elements")
    torch.testing.assert_close(per_element, per_step / 14)


def test_element_average_with_a_chunk_hinge_is_refused() -> None:
    from acorn.errors import ConfigError

    with pytest.raises(ConfigError, match="needs contrastive_distance 'step'"):
        ACTConfig.compact(contrastive_distance="chunk", contrastive_average="elements")
