"""IBRL, imitation-bootstrapped RL (Hu, Mirchandani & Sadigh 2023), for the pixel methods.

A behaviour-cloning actor is trained on the demos from pixels (with the method's own encoder
architecture, its own weights and the training crop), then frozen. From then on two actors propose
an action for every observation: the RL actor and the BC actor. The one the target critic rates
higher (the minimum of its twin Qs) is taken, both when acting and in the Bellman target. So the
demos' behaviour is used for as long as the critic thinks it better, and a randomly initialised
critic cannot wash it out of the policy. SAC's entropy bonus goes with the RL action only: the BC
action is deterministic, so the target takes `min Q(o', a_BC)` for it and `min Q(o', a_RL) - alpha
log pi(a_RL | o')` for the RL action, whichever action had the higher Q. IBRL's warm-up episodes
come from the BC actor with Gaussian noise (`IBRLConfig.warmup_noise`) instead of uniform actions.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import torch
from torch import Tensor, nn

from dcct.agents.optim import adam
from dcct.errors import DcctError
from dcct.limits import check_learning_rate
from dcct.models.base import Encoder


@dataclass(frozen=True)
class IBRLConfig:
    """IBRL's options; off in both presets."""

    enabled: bool = False
    """Train a BC actor on the demos first and let it propose actions beside the RL actor."""
    bc_iterations: int = 2000
    """BC steps on demo batches (the run's batch size) before the first env step; the BC actor is
    frozen after them."""
    bc_lr: float = 1e-4
    """Adam learning rate of the BC actor (IBRL's)."""
    warmup_noise: float = 0.1
    """Std of the Gaussian noise on the BC actor's actions in the warm-up steps (`init_random_steps`),
    which IBRL takes from BC rollouts; IBRL's exploration noise is 0.1."""

    def __post_init__(self) -> None:
        if not isinstance(self.bc_iterations, int) or isinstance(self.bc_iterations, bool) or self.bc_iterations < 1:
            raise DcctError(f"--ibrl.bc-iterations must be a positive integer, got {self.bc_iterations!r}")
        check_learning_rate(self.bc_lr, "IBRL bc_lr")
        if not 0 <= self.warmup_noise <= 1:
            raise DcctError(f"--ibrl.warmup-noise must be in [0, 1], got {self.warmup_noise}")


class BCActor(nn.Module):
    """A deterministic policy on pixels: its own encoder, then a tanh MLP head."""

    def __init__(self, encoder: Encoder, head: nn.Module):
        super().__init__()
        self.encoder = encoder
        self.head = head

    def forward(self, obs: Mapping[str, Tensor]) -> Tensor:
        return torch.tanh(self.head(self.encoder(obs)))


class ImitationProposer:
    """The frozen BC actor of IBRL, its training, and the choice between two proposals."""

    def __init__(self, actor: BCActor, config: IBRLConfig):
        self.actor = actor
        self.config = config
        self.optimizer = adam(actor.parameters(), lr=config.bc_lr, betas=(0.9, 0.999))
        self.frozen = False

    def train_step(self, obs: Mapping[str, Tensor], action: Tensor) -> float:
        """One BC step, ||mu_BC(o) - a_demo||^2 on (augmented) demo views."""
        if self.frozen:
            raise DcctError("the BC actor is frozen once RL starts; IBRL trains it before the first env step")
        loss = (self.actor(obs) - action).pow(2).sum(-1).mean()
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()
        return float(loss.item())

    def freeze(self) -> None:
        self.frozen = True
        self.actor.requires_grad_(False)

    @torch.no_grad()
    def propose(self, obs: Mapping[str, Tensor]) -> Tensor:
        return self.actor(obs)

    def state_dict(self) -> dict[str, Any]:
        return {"actor": self.actor.state_dict(), "optimizer": self.optimizer.state_dict(), "frozen": self.frozen}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.actor.load_state_dict(state["actor"])
        self.optimizer.load_state_dict(state["optimizer"])
        if state["frozen"]:
            self.freeze()


def take_higher(q_rl: Tensor, q_bc: Tensor) -> Tensor:
    """(B, 1) bool: where the BC proposal's Q beats the RL proposal's (ties go to RL)."""
    return q_bc > q_rl
