"""The `state-sac` oracle's agent: `SACAgent` itself, on Fetch's state vector instead of pixels.

The encoder is the identity on the "state" entry (no weights, so the encoder EMA and the critic
optimizer's encoder group are empty), and the augmentation is the identity. Everything else, the
actor, the twin Q heads, the losses, the Q-filtered BC term, the schedules and the checkpoints, is
`SACAgent`'s, with the same `SACConfig`.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
from torch import Tensor

from dcct.agents.sac import SACAgent, SACConfig
from dcct.envs.fetch_state import STATE_VIEW, state_dim
from dcct.models.base import Encoder


class StateEncoder(Encoder):
    """Identity on the float32 state vector: (B, D) -> (B, D) features."""

    def __init__(self, dim: int):
        super().__init__()
        self.views = (STATE_VIEW,)
        self.feature_dim = dim

    def forward(self, obs: Mapping[str, Tensor]) -> Tensor:
        return obs[STATE_VIEW].float()


class StateSACAgent(SACAgent):
    """SAC on state vectors: no crop when training or acting."""

    def augment(self, obs: Mapping[str, Tensor]) -> dict[str, Tensor]:
        return dict(obs)

    def eval_view(self, obs: Mapping[str, Tensor]) -> dict[str, Tensor]:
        return dict(obs)


def make_state_agent(
    task: str, action_dim: int = 4, device: torch.device | str = "cpu", sac_config: SACConfig | None = None
) -> StateSACAgent:
    """The oracle's agent for `task`'s state vector (`dcct.envs.fetch_state.state_dim`)."""
    # crop_size is a pixel notion; the identity augmentation never reads it.
    return StateSACAgent(StateEncoder(state_dim(task)), action_dim, crop_size=0, device=device, config=sac_config)
