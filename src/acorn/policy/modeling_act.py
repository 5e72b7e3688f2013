# Over 400 lines: one model file, as LeRobot's policies/act/modeling_act.py that it follows (the
# whole ACT network: backbone glue, VAE encoder, transformer, action head).
"""ACT (Action Chunking with Transformers) as LeRobot implements it, plus the policy wrapper.

:class:`ACT` mirrors ``lerobot.policies.act.modeling_act.ACT`` module for module, so its state
dict keys and numerics equal LeRobot's (``model.*`` in a LeRobot checkpoint): a ResNet18 image
backbone, a transformer encoder over ``[latent, state, image tokens]``, a decoder that turns
``chunk_size`` zero queries into actions, and a CVAE encoder over ``[cls, state, action chunk]``
used in training only (``z = 0`` at inference).

:class:`ACTPolicy` adds MEAN_STD normalisation (inputs: ``(x - mean) / (std + 1e-8)``; outputs:
``x * std + mean``), the training objective (LeRobot's L1 + KL, or ACORN), the action queue of
``select_action`` and optional temporal ensembling. Batches are dicts of tensors keyed as
LeRobot's: ``observation.state`` (B, 14), ``observation.images.top`` (B, 3, H, W) float in
[0, 1], and in training ``action`` (B, k, 14) and ``action_is_pad`` (B, k) in raw units.
"""

from __future__ import annotations

import math
from itertools import chain

import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812
from torch import Tensor, nn

from acorn.deploy.chunking import ChunkingConfig, ChunkPlan
from acorn.errors import CheckpointError, ConfigError
from acorn.policy import acorn_objective as objective
from acorn.policy.backbone import ResNet18Backbone
from acorn.policy.configuration_act import ACTION_KEY, IMAGE_KEY, STATE_KEY, ACTConfig

NORM_EPS = 1e-8
Stats = dict[str, dict[str, Tensor]]


# --------------------------------------------------------------------------------------------
# Positional embeddings
# --------------------------------------------------------------------------------------------
def create_sinusoidal_pos_embedding(num_positions: int, dimension: int) -> Tensor:
    """1D sinusoidal table ``(num_positions, dimension)`` as in "Attention is all you need".

    Computed in float64 numpy and cast, as LeRobot does, so the buffer matches bit for bit.
    """
    position = np.arange(num_positions, dtype=np.float64)[:, None]  # (P, 1)
    hid = np.arange(dimension)
    table = position / np.power(10000, 2 * (hid // 2) / dimension)  # (P, D)
    table[:, 0::2] = np.sin(table[:, 0::2])
    table[:, 1::2] = np.cos(table[:, 1::2])
    return torch.from_numpy(table).float()


class ACTSinusoidalPositionEmbedding2d(nn.Module):
    """2D sinusoidal embedding of a feature map: half the channels for y, half for x (DETR).

    ``dimension`` is per axis (the output has ``2 * dimension`` channels); coordinates are
    normalised to (0, 2 pi].
    """

    def __init__(self, dimension: int) -> None:
        super().__init__()
        self.dimension = dimension
        self._two_pi = 2 * math.pi
        self._eps = 1e-6
        self._temperature = 10000

    def forward(self, x: Tensor) -> Tensor:
        """``x`` (B, C, H, W) -> embedding (1, 2*dimension, H, W)."""
        not_mask = torch.ones_like(x[0, :1])  # (1, H, W)
        y_range = not_mask.cumsum(1, dtype=torch.float32)  # (1, H, W) 1..H
        x_range = not_mask.cumsum(2, dtype=torch.float32)  # (1, H, W) 1..W
        y_range = y_range / (y_range[:, -1:, :] + self._eps) * self._two_pi
        x_range = x_range / (x_range[:, :, -1:] + self._eps) * self._two_pi
        inverse_frequency = self._temperature ** (
            2 * (torch.arange(self.dimension, dtype=torch.float32, device=x.device) // 2) / self.dimension
        )  # (dimension,)
        x_range = x_range.unsqueeze(-1) / inverse_frequency  # (1, H, W, dimension)
        y_range = y_range.unsqueeze(-1) / inverse_frequency  # (1, H, W, dimension)
        pos_embed_x = torch.stack((x_range[..., 0::2].sin(), x_range[..., 1::2].cos()), dim=-1).flatten(3)
        pos_embed_y = torch.stack((y_range[..., 0::2].sin(), y_range[..., 1::2].cos()), dim=-1).flatten(3)
        return torch.cat((pos_embed_y, pos_embed_x), dim=3).permute(0, 3, 1, 2)  # (1, 2*dimension, H, W)


def _activation(name: str):  # type: ignore[no-untyped-def]
    if name == "relu":
        return F.relu
    if name == "gelu":
        return F.gelu
    if name == "glu":
        return F.glu
    raise ConfigError(f"feedforward_activation must be relu, gelu or glu, got {name!r}")


# --------------------------------------------------------------------------------------------
# Transformer (sequence-first tensors, as torch.nn.MultiheadAttention's default)
# --------------------------------------------------------------------------------------------
class ACTEncoderLayer(nn.Module):
    """Self-attention + feed-forward; positional embedding added to queries and keys only."""

    def __init__(self, config: ACTConfig) -> None:
        super().__init__()
        self.self_attn = nn.MultiheadAttention(config.dim_model, config.n_heads, dropout=config.dropout)
        self.linear1 = nn.Linear(config.dim_model, config.dim_feedforward)
        self.dropout = nn.Dropout(config.dropout)
        self.linear2 = nn.Linear(config.dim_feedforward, config.dim_model)
        self.norm1 = nn.LayerNorm(config.dim_model)
        self.norm2 = nn.LayerNorm(config.dim_model)
        self.dropout1 = nn.Dropout(config.dropout)
        self.dropout2 = nn.Dropout(config.dropout)
        self.activation = _activation(config.feedforward_activation)
        self.pre_norm = config.pre_norm

    def forward(self, x: Tensor, pos_embed: Tensor | None = None, key_padding_mask: Tensor | None = None) -> Tensor:
        skip = x  # (S, B, D)
        if self.pre_norm:
            x = self.norm1(x)
        q = k = x if pos_embed is None else x + pos_embed
        x = self.self_attn(q, k, value=x, key_padding_mask=key_padding_mask)[0]  # (S, B, D)
        x = skip + self.dropout1(x)
        if self.pre_norm:
            skip = x
            x = self.norm2(x)
        else:
            x = self.norm1(x)
            skip = x
        x = self.linear2(self.dropout(self.activation(self.linear1(x))))
        x = skip + self.dropout2(x)
        if not self.pre_norm:
            x = self.norm2(x)
        return x


class ACTEncoder(nn.Module):
    """A stack of encoder layers; a final LayerNorm only with ``pre_norm``."""

    def __init__(self, config: ACTConfig, is_vae_encoder: bool = False) -> None:
        super().__init__()
        num_layers = config.n_vae_encoder_layers if is_vae_encoder else config.n_encoder_layers
        self.layers = nn.ModuleList([ACTEncoderLayer(config) for _ in range(num_layers)])
        self.norm: nn.Module = nn.LayerNorm(config.dim_model) if config.pre_norm else nn.Identity()

    def forward(self, x: Tensor, pos_embed: Tensor | None = None, key_padding_mask: Tensor | None = None) -> Tensor:
        for layer in self.layers:
            x = layer(x, pos_embed=pos_embed, key_padding_mask=key_padding_mask)
        out: Tensor = self.norm(x)
        return out


class ACTDecoderLayer(nn.Module):
    """Self-attention over the queries, cross-attention to the encoder, feed-forward."""

    def __init__(self, config: ACTConfig) -> None:
        super().__init__()
        self.self_attn = nn.MultiheadAttention(config.dim_model, config.n_heads, dropout=config.dropout)
        self.multihead_attn = nn.MultiheadAttention(config.dim_model, config.n_heads, dropout=config.dropout)
        self.linear1 = nn.Linear(config.dim_model, config.dim_feedforward)
        self.dropout = nn.Dropout(config.dropout)
        self.linear2 = nn.Linear(config.dim_feedforward, config.dim_model)
        self.norm1 = nn.LayerNorm(config.dim_model)
        self.norm2 = nn.LayerNorm(config.dim_model)
        self.norm3 = nn.LayerNorm(config.dim_model)
        self.dropout1 = nn.Dropout(config.dropout)
        self.dropout2 = nn.Dropout(config.dropout)
        self.dropout3 = nn.Dropout(config.dropout)
        self.activation = _activation(config.feedforward_activation)
        self.pre_norm = config.pre_norm

    def forward(self, x: Tensor, encoder_out: Tensor, decoder_pos_embed: Tensor, encoder_pos_embed: Tensor) -> Tensor:
        skip = x  # (T, B, D)
        if self.pre_norm:
            x = self.norm1(x)
        q = k = x + decoder_pos_embed
        x = self.self_attn(q, k, value=x)[0]  # (T, B, D)
        x = skip + self.dropout1(x)
        if self.pre_norm:
            skip = x
            x = self.norm2(x)
        else:
            x = self.norm1(x)
            skip = x
        x = self.multihead_attn(
            query=x + decoder_pos_embed, key=encoder_out + encoder_pos_embed, value=encoder_out
        )[0]  # (T, B, D)
        x = skip + self.dropout2(x)
        if self.pre_norm:
            skip = x
            x = self.norm3(x)
        else:
            x = self.norm2(x)
            skip = x
        x = self.linear2(self.dropout(self.activation(self.linear1(x))))
        x = skip + self.dropout3(x)
        if not self.pre_norm:
            x = self.norm3(x)
        return x


class ACTDecoder(nn.Module):
    """Every decoder layer in sequence, then one LayerNorm.

    The original ACT repository kept only the first layer's output when n_decoder_layers > 1;
    LeRobot (and this class) applies all of them.
    """

    def __init__(self, config: ACTConfig) -> None:
        super().__init__()
        self.layers = nn.ModuleList([ACTDecoderLayer(config) for _ in range(config.n_decoder_layers)])
        self.norm = nn.LayerNorm(config.dim_model)

    def forward(self, x: Tensor, encoder_out: Tensor, decoder_pos_embed: Tensor, encoder_pos_embed: Tensor) -> Tensor:
        for layer in self.layers:
            x = layer(x, encoder_out, decoder_pos_embed=decoder_pos_embed, encoder_pos_embed=encoder_pos_embed)
        out: Tensor = self.norm(x)
        return out


# --------------------------------------------------------------------------------------------
# ACT network
# --------------------------------------------------------------------------------------------
class ACT(nn.Module):
    """The ACT network on normalised inputs (LeRobot's inner ``model``)."""

    def __init__(self, config: ACTConfig) -> None:
        super().__init__()
        self.config = config
        d = config.dim_model
        if config.use_vae:
            self.vae_encoder = ACTEncoder(config, is_vae_encoder=True)
            self.vae_encoder_cls_embed = nn.Embedding(1, d)
            self.vae_encoder_robot_state_input_proj = nn.Linear(config.state_dim, d)
            self.vae_encoder_action_input_proj = nn.Linear(config.action_dim, d)
            self.vae_encoder_latent_output_proj = nn.Linear(d, config.latent_dim * 2)
            # [cls, state, a_1..a_k]
            self.register_buffer(
                "vae_encoder_pos_enc", create_sinusoidal_pos_embedding(2 + config.chunk_size, d).unsqueeze(0)
            )  # (1, k+2, D)
        self.backbone = ResNet18Backbone()
        self.encoder = ACTEncoder(config)
        self.decoder = ACTDecoder(config)
        self.encoder_robot_state_input_proj = nn.Linear(config.state_dim, d)
        self.encoder_latent_input_proj = nn.Linear(config.latent_dim, d)
        self.encoder_img_feat_input_proj = nn.Conv2d(ResNet18Backbone.out_channels, d, kernel_size=1)
        self.encoder_1d_feature_pos_embed = nn.Embedding(2, d)  # rows: latent, state
        self.encoder_cam_feat_pos_embed = ACTSinusoidalPositionEmbedding2d(d // 2)
        self.decoder_pos_embed = nn.Embedding(config.chunk_size, d)
        self.action_head = nn.Linear(d, config.action_dim)
        for p in chain(self.encoder.parameters(), self.decoder.parameters()):
            if p.dim() > 1:
                nn.init.xavier_uniform_(p)

    def forward(
        self, batch: dict[str, Tensor], latent_noise: Tensor | None = None
    ) -> tuple[Tensor, tuple[Tensor | None, Tensor | None]]:
        """Predict a normalised action chunk.

        Args:
            batch: normalised ``observation.state`` (B, S), ``observation.images.top``
                (B, 3, H, W); in training also normalised ``action`` (B, k, A) and
                ``action_is_pad`` (B, k).
            latent_noise: the standard-normal draw of the reparameterisation (B, L); None draws
                ``torch.randn_like(mu)`` as LeRobot does.

        Returns:
            ``(actions (B, k, A), (mu (B, L), log_sigma_x2 (B, L)))``; mu and log_sigma_x2 are
            None outside the training-with-VAE path (then the latent is zero).
        """
        state = batch[STATE_KEY]  # (B, S)
        image = batch[IMAGE_KEY]  # (B, 3, H, W)
        batch_size = image.shape[0]
        mu: Tensor | None = None
        log_sigma_x2: Tensor | None = None
        if self.config.use_vae and self.training and ACTION_KEY in batch:
            cls_embed = self.vae_encoder_cls_embed.weight.unsqueeze(0).expand(batch_size, 1, -1)  # (B, 1, D)
            state_embed = self.vae_encoder_robot_state_input_proj(state).unsqueeze(1)  # (B, 1, D)
            action_embed = self.vae_encoder_action_input_proj(batch[ACTION_KEY])  # (B, k, D)
            vae_in = torch.cat([cls_embed, state_embed, action_embed], dim=1)  # (B, k+2, D)
            pos_embed = self.vae_encoder_pos_enc.clone().detach()  # type: ignore[operator]  # (1, k+2, D), a buffer
            cls_joint_is_pad = torch.zeros((batch_size, 2), dtype=torch.bool, device=state.device)
            key_padding_mask = torch.cat([cls_joint_is_pad, batch["action_is_pad"]], dim=1)  # (B, k+2)
            cls_out = self.vae_encoder(
                vae_in.permute(1, 0, 2), pos_embed=pos_embed.permute(1, 0, 2), key_padding_mask=key_padding_mask
            )[0]  # (B, D): the cls token
            latent_params = self.vae_encoder_latent_output_proj(cls_out)  # (B, 2L)
            mu = latent_params[:, : self.config.latent_dim]  # (B, L)
            log_sigma_x2 = latent_params[:, self.config.latent_dim :]  # (B, L)
            noise = torch.randn_like(mu) if latent_noise is None else latent_noise
            latent = mu + log_sigma_x2.div(2).exp() * noise  # (B, L)
        else:
            latent = torch.zeros((batch_size, self.config.latent_dim), dtype=torch.float32, device=state.device)

        tokens = [self.encoder_latent_input_proj(latent), self.encoder_robot_state_input_proj(state)]  # 2 x (B, D)
        pos = list(self.encoder_1d_feature_pos_embed.weight.unsqueeze(1))  # 2 x (1, D)
        features = self.backbone(image)  # (B, 512, h, w)
        cam_pos = self.encoder_cam_feat_pos_embed(features).to(dtype=features.dtype)  # (1, D, h, w)
        cam_tokens = self.encoder_img_feat_input_proj(features)  # (B, D, h, w)
        cam_tokens = cam_tokens.flatten(2).permute(2, 0, 1)  # (h*w, B, D), row-major pixels
        cam_pos = cam_pos.flatten(2).permute(2, 0, 1)  # (h*w, 1, D)
        tokens.extend(list(cam_tokens))
        pos.extend(list(cam_pos))
        encoder_in = torch.stack(tokens, dim=0)  # (2+h*w, B, D)
        encoder_pos = torch.stack(pos, dim=0)  # (2+h*w, 1, D)

        encoder_out = self.encoder(encoder_in, pos_embed=encoder_pos)  # (2+h*w, B, D)
        decoder_in = torch.zeros(
            (self.config.chunk_size, batch_size, self.config.dim_model), dtype=encoder_pos.dtype, device=encoder_pos.device
        )  # (k, B, D)
        decoder_out = self.decoder(
            decoder_in, encoder_out, encoder_pos_embed=encoder_pos, decoder_pos_embed=self.decoder_pos_embed.weight.unsqueeze(1)
        )  # (k, B, D)
        actions = self.action_head(decoder_out.transpose(0, 1))  # (B, k, A)
        return actions, (mu, log_sigma_x2)


# --------------------------------------------------------------------------------------------
# Policy
# --------------------------------------------------------------------------------------------
def stats_to_tensors(stats: dict[str, dict[str, object]]) -> Stats:
    """``{feature: {"mean", "std"}}`` of arrays -> float32 tensors, checking the three features."""
    out: Stats = {}
    for key in (STATE_KEY, IMAGE_KEY, ACTION_KEY):
        if key not in stats or "mean" not in stats[key] or "std" not in stats[key]:
            raise CheckpointError(
                f"normalisation statistics need mean and std for {STATE_KEY}, {IMAGE_KEY} and "
                f"{ACTION_KEY}; got {sorted(stats)}"
            )
        out[key] = {s: torch.as_tensor(np.asarray(stats[key][s]), dtype=torch.float32).clone() for s in ("mean", "std")}
        if key == IMAGE_KEY:  # per-channel statistics, broadcast over (3, H, W)
            out[key] = {s: t.reshape(3, 1, 1) if t.numel() == 3 else t for s, t in out[key].items()}
    return out


class ACTPolicy(nn.Module):
    """ACT with normalisation, objective and action queue (LeRobot's ``ACTPolicy`` contract).

    ``stats`` are MEAN_STD statistics in raw units: state/action ``(14,)``, image ``(3, 1, 1)``.
    The normalisation tensors are kept as a plain dict (moved with :meth:`to`), not as module
    buffers, so :meth:`state_dict` holds exactly LeRobot's ``model.*`` keys.
    """

    def __init__(self, config: ACTConfig, stats: dict[str, dict[str, object]]) -> None:
        super().__init__()
        self.config = config
        self.model = ACT(config)
        self.stats = stats_to_tensors(stats)
        self._check_stats()
        ensembling = config.temporal_ensemble_coeff is not None
        # The one chunk executor of every path (ACT's queue, or its temporal ensembling).
        self.chunking = ChunkingConfig(n_action_steps=1 if ensembling else config.n_action_steps,
                                       temporal_ensemble_coeff=config.temporal_ensemble_coeff)
        self.reset()

    def _check_stats(self) -> None:
        expected = {
            STATE_KEY: (self.config.state_dim,),
            ACTION_KEY: (self.config.action_dim,),
            IMAGE_KEY: (3, 1, 1),
        }
        for key, shape in expected.items():
            for stat, tensor in self.stats[key].items():
                if tuple(tensor.shape) != shape:
                    raise CheckpointError(
                        f"statistic {key}.{stat} has shape {tuple(tensor.shape)}, the config needs {shape}"
                    )
                if not torch.isfinite(tensor).all():
                    raise CheckpointError(f"statistic {key}.{stat} holds NaN or Inf")

    def _apply(self, fn, recurse=True):  # type: ignore[no-untyped-def]
        super()._apply(fn, recurse)  # type: ignore[no-untyped-call]  # torch leaves Module._apply unannotated
        self.stats = {k: {s: fn(t) for s, t in v.items()} for k, v in self.stats.items()}
        return self

    # --- normalisation -----------------------------------------------------------------------
    def normalize(self, key: str, x: Tensor) -> Tensor:
        """``(x - mean) / (std + 1e-8)`` with the statistics of ``key``."""
        return (x - self.stats[key]["mean"]) / (self.stats[key]["std"] + NORM_EPS)

    def unnormalize_action(self, x: Tensor) -> Tensor:
        """``x * std + mean`` (no epsilon, as LeRobot)."""
        return x * self.stats[ACTION_KEY]["std"] + self.stats[ACTION_KEY]["mean"]

    def normalize_inputs(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        out = dict(batch)
        out[STATE_KEY] = self.normalize(STATE_KEY, batch[STATE_KEY])  # (B, S)
        out[IMAGE_KEY] = self.normalize(IMAGE_KEY, batch[IMAGE_KEY])  # (B, 3, H, W)
        return out

    # --- inference -----------------------------------------------------------------------------
    def reset(self) -> None:
        """Clear the action queue / ensembler; call at every episode start."""
        self._plan = ChunkPlan(self.chunking)
        self._step = 0
        self._batch_shape: tuple[int, int] = (0, 0)  # (B, A) of the newest chunk

    @property
    def needs_observation(self) -> bool:
        """Whether the next :meth:`select_action` predicts a chunk (looks at its batch)."""
        return self._plan.needs_chunk(self._step)

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor]) -> Tensor:
        """Raw-unit chunk ``(B, k, A)`` for a batch of raw observations (latent = 0)."""
        self.eval()
        actions = self.model(self.normalize_inputs(batch))[0]  # (B, k, A) normalised
        return self.unnormalize_action(actions)

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor]) -> Tensor:
        """One action ``(B, A)``: the queue's next row (re-planning every ``n_action_steps``), or the
        temporally ensembled action, through :class:`acorn.deploy.chunking.ChunkPlan`."""
        self.eval()
        if self._plan.needs_chunk(self._step):
            chunk = self.predict_action_chunk(batch)  # (B, k, A)
            batch_size, k, action_dim = chunk.shape
            self._batch_shape = (batch_size, action_dim)
            # One plan over the flattened batch: row i holds every element's action i.
            self._plan.add_chunk(self._step, chunk.transpose(0, 1).reshape(k, -1).cpu().numpy())  # (k, B*A)
        action = self._plan.action_for(self._step)
        assert action is not None  # a chunk was just added for this step or covers it
        self._step += 1
        device = next(self.parameters()).device
        return torch.from_numpy(action.reshape(self._batch_shape)).to(dtype=torch.float32, device=device)

    # --- training ----------------------------------------------------------------------------
    def forward(
        self,
        batch: dict[str, Tensor],
        *,
        latent_noise: Tensor | None = None,
        generator: torch.Generator | None = None,
    ) -> tuple[Tensor, dict[str, float]]:
        """Training loss on a raw-unit batch and its components for logging.

        ``objective == "act"``: LeRobot's ``L1 + kl_weight * KL`` (L1 averaged over every
        element with padded steps zeroed, as LeRobot). ``"acorn"``: :func:`acorn_loss`.
        ``generator`` seeds the ACORN negatives; ``latent_noise`` replaces the VAE draw.
        """
        norm = self.normalize_inputs(batch)
        raw_action = batch[ACTION_KEY]  # (B, k, A) raw units
        norm[ACTION_KEY] = self.normalize(ACTION_KEY, raw_action)  # (B, k, A)
        is_pad = batch["action_is_pad"]  # (B, k)
        actions_hat, (mu, log_sigma_x2) = self.model(norm, latent_noise=latent_noise)  # (B, k, A)
        kld = (
            objective.kl_divergence(mu, log_sigma_x2)
            if self.config.use_vae and mu is not None and log_sigma_x2 is not None
            else actions_hat.new_zeros(())
        )
        if self.config.objective == "act":
            l1 = (F.l1_loss(norm[ACTION_KEY], actions_hat, reduction="none") * ~is_pad.unsqueeze(-1)).mean()
            loss = l1 + self.config.kl_weight * kld
            return loss, {"l1_loss": l1.item(), "kld_loss": kld.item(), "loss": loss.item()}
        if self.config.negative_space == "raw":
            negatives = self.normalize(ACTION_KEY, objective.dual_perturbation_negatives(
                raw_action, self.config.negative_sigmas, self.config.micro_perturbation_std,
                eta_draw=self.config.negative_eta, generator=generator))  # (B, k, A)
        else:
            negatives = objective.dual_perturbation_negatives(
                norm[ACTION_KEY], self.config.negative_sigmas, self.config.micro_perturbation_std,
                eta_draw=self.config.negative_eta, generator=generator)  # (B, k, A)
        terms = objective.acorn_loss(
            actions_hat, norm[ACTION_KEY], negatives, is_pad, kld,
            huber_delta=self.config.huber_delta,
            kl_weight=self.config.kl_weight,
            margin=self.config.contrastive_margin,
            curriculum_k=self.config.curriculum_k,
            joint_weights=objective.joint_priority_weights(self.config),
            use_contrastive=self.config.use_contrastive,
            distance=self.config.contrastive_distance,
            average=self.config.contrastive_average,
        )
        log = {name: float(value.detach()) for name, value in terms.items()}
        return terms["loss"], log
