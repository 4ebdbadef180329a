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

from dcct.agents.sac import SACAgent, Window
from dcct.agents.sac_config import SACConfig
from dcct.envs.tasks import STATE_VIEW, state_dim
from dcct.envs.tasks import action_dim as fetch_action_dim
from dcct.models.base import Encoder

#: Floor of the per-dimension std used to normalise states, and the clip of the result.
MIN_STD, CLIP = 0.01, 5.0


class StateEncoder(Encoder):
    """The float32 state vector, standardised: (B, D) -> (B, D) features, no trainable weights.

    `offset` and `scale` start as 0 and 1 (the identity) and are buffers, so checkpoints carry them;
    `fit` sets them from a sample of states (the demos').
    """

    offset: Tensor
    scale: Tensor

    def __init__(self, dim: int):
        super().__init__()
        self.views = (STATE_VIEW,)
        self.feature_dim = dim
        self.register_buffer("offset", torch.zeros(dim))
        self.register_buffer("scale", torch.ones(dim))

    @torch.no_grad()
    def fit(self, states: Tensor) -> None:
        """Standardise by the mean and std (floored at MIN_STD) of `states`, (N, D)."""
        self.offset.copy_(states.mean(0))
        self.scale.copy_(states.std(0).clamp(min=MIN_STD))

    def forward(self, obs: Mapping[str, Tensor]) -> Tensor:
        return ((obs[STATE_VIEW].float() - self.offset) / self.scale).clamp(-CLIP, CLIP)


class StateSACAgent(SACAgent):
    """SAC on state vectors: no crop when training or acting."""

    def draw_window(self, obs: Mapping[str, Tensor]) -> Window:
        return ()

    def cut_window(self, obs: Mapping[str, Tensor], window: Window) -> dict[str, Tensor]:
        return dict(obs)

    def acting_view(self, obs: Mapping[str, Tensor]) -> dict[str, Tensor]:
        return dict(obs)

    def fit_normalisation(self, states: Tensor) -> None:
        """Standardise the inputs of every network (the critic's and its target's encoder) by `states`."""
        for encoder in (self.critic.encoder, self.critic_target.encoder):
            assert isinstance(encoder, StateEncoder)
            encoder.fit(states.to(self.device))


def make_state_agent(
    task: str, action_dim: int | None = None, device: torch.device | str = "cpu", sac_config: SACConfig | None = None
) -> StateSACAgent:
    """The oracle's agent for `task`'s state vector (`dcct.envs.tasks.state_dim`); `action_dim`
    defaults to the Fetch envs' action space."""
    dim = fetch_action_dim() if action_dim is None else action_dim
    # crop_size is a pixel notion; the identity augmentation never reads it.
    return StateSACAgent(StateEncoder(state_dim(task)), dim, crop_size=0, device=device, config=sac_config)
