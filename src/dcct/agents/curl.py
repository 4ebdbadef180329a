"""CURL: contrastive pretraining of the critic's encoder on the demonstrations (paper eq. 1).

The query encoder is the critic's encoder; the key encoder is its EMA, which is the critic's
target encoder (as in CURL and FERM). Anchor and positive are two independent random crops of
the same observation; the other positives in the batch are the negatives. Scores are bilinear,
z_a^T W z_pos, and the loss is the cross-entropy of each anchor's row against the diagonal.

FERM's recipe (`agent rad_sac`, `--warmup_cpc 1600 --warmup_cpc_ema`) pretrains and then runs
plain SAC + crop, with no contrastive loss during RL: `CurlConfig.during_rl` is False by default.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from dcct.agents.ema import ema_update
from dcct.agents.optim import adam
from dcct.agents.precision import encode
from dcct.data.augment import random_crop
from dcct.errors import DcctError
from dcct.limits import check_learning_rate, check_sizes
from dcct.models.base import Encoder

#: Returns a batch of uint8 observations at the rendered size (view -> (B, C, H, W)), e.g. demo frames.
SampleFn = Callable[[], Mapping[str, Tensor]]


@dataclass(frozen=True)
class CurlConfig:
    """CURL hyperparameters; defaults follow FERM, with this paper's 2000 iterations."""

    iterations: int = 2000
    """Pretraining iterations on the demonstrations (FERM 1600; the paper found 2000 enough)."""
    batch_size: int = 128
    """Observations per contrastive batch (FERM samples the SAC batch size)."""
    lr: float = 1e-3
    """Adam learning rate of the encoder and W (FERM's encoder_lr)."""
    key_tau: float = 0.05
    """EMA rate of the key encoder after each pretraining step (FERM uses its encoder tau)."""
    ema_during_pretraining: bool = True
    """Update the key encoder by EMA during pretraining (FERM's --warmup_cpc_ema). If False it
    stays at its initial weights until RL's target updates move it."""
    during_rl: bool = False
    """Also take a contrastive step during RL, as an auxiliary loss (CURL does; FERM does not)."""
    update_every: int = 1
    """With `during_rl`: a contrastive step every this many agent updates."""

    def __post_init__(self) -> None:
        check_learning_rate(self.lr, "CURL lr")
        check_sizes("curl", {"batch_size": self.batch_size})
        for name in ("iterations", "batch_size", "update_every"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < (0 if name == "iterations" else 1):
                raise DcctError(
                    f"CURL {name} must be a {'non-negative' if name == 'iterations' else 'positive'} integer, "
                    f"got {value!r}"
                )
        if not 0.0 < self.key_tau <= 1.0:
            raise DcctError(f"CURL key_tau must be in (0, 1], got {self.key_tau!r}")


def info_nce(z_anchor: Tensor, z_positive: Tensor, W: Tensor) -> Tensor:
    """Mean InfoNCE loss (eq. 1) of anchors (B, D) against positives (B, D) with bilinear W (D, D).

    logits[i, j] = z_anchor[i]^T W z_positive[j], minus each row's max (for stability; the loss is
    unchanged), and cross-entropy against the diagonal: positive j = i, negatives j != i.
    """
    logits = z_anchor @ W @ z_positive.T
    logits = logits - logits.max(dim=1, keepdim=True).values
    labels = torch.arange(logits.shape[0], device=logits.device)
    return F.cross_entropy(logits, labels)


class Curl:
    """The contrastive objective and its optimizer, on a query encoder and its EMA key encoder."""

    def __init__(
        self,
        query_encoder: Encoder,
        key_encoder: Encoder,
        crop_size: int,
        config: CurlConfig | None = None,
        device: torch.device | str = "cpu",
        precision: str = "fp32",
        generator: torch.Generator | None = None,
    ):
        self.config = config if config is not None else CurlConfig()
        self.device, self.precision = torch.device(device), precision
        self.query_encoder, self.key_encoder = query_encoder, key_encoder
        self.crop_size = crop_size
        self.generator = generator
        """The random stream of the contrastive crops (None: torch's global one)."""
        dim = query_encoder.feature_dim
        self.W = nn.Parameter(torch.rand(dim, dim, device=device))  # CURL's init
        # One optimizer over encoder and W: one step per contrastive loss (FERM's code took two).
        self.optimizer = adam([*query_encoder.parameters(), self.W], lr=self.config.lr)

    def loss(self, obs: Mapping[str, Tensor]) -> Tensor:
        """InfoNCE of two independent random crops of each uint8 observation at the rendered size."""
        anchor, positive = (random_crop(obs, self.crop_size, self.generator) for _ in range(2))
        z_anchor = encode(self.query_encoder, anchor, self.device, self.precision)
        with torch.no_grad():
            z_positive = encode(self.key_encoder, positive, self.device, self.precision)
        return info_nce(z_anchor, z_positive, self.W)

    def update(self, obs: Mapping[str, Tensor], ema: bool) -> Tensor:
        """One contrastive step; with `ema`, then move the key encoder toward the query encoder.

        Returns the loss, detached (a 0-d tensor: no device sync here).
        """
        loss = self.loss(obs)
        self.optimizer.zero_grad(set_to_none=True)
        torch.autograd.backward(loss)
        self.optimizer.step()
        if ema:
            ema_update(self.query_encoder, self.key_encoder, self.config.key_tau)
        return loss.detach()

    def pretrain(self, sample_fn: SampleFn, iterations: int | None = None) -> list[float]:
        """Contrastive pretraining on the batches `sample_fn` draws; returns the loss of each iteration.

        `iterations` defaults to the config's. The key encoder follows by EMA when
        `ema_during_pretraining`. The losses reach the host once, at the end.
        """
        iterations = self.config.iterations if iterations is None else iterations
        views = self.query_encoder.views
        losses = []
        for _ in range(iterations):
            obs = sample_fn()
            losses.append(self.update({v: obs[v] for v in views}, ema=self.config.ema_during_pretraining))
        return torch.stack(losses).tolist() if losses else []

    def state_dict(self) -> dict[str, Any]:
        return {"W": self.W.detach().clone(), "optimizer": self.optimizer.state_dict()}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        with torch.no_grad():
            self.W.copy_(state["W"])
        self.optimizer.load_state_dict(state["optimizer"])
