"""The agent that a run's config describes: a pixel method's, with its encoder, or the state oracle's."""

from __future__ import annotations

import torch

from dcct.agents.factory import make_agent
from dcct.agents.sac import SACAgent
from dcct.agents.state_sac import make_state_agent
from dcct.methods import get_method
from dcct.train.config import TrainConfig


def agent_for(config: TrainConfig, action_dim: int, device: torch.device | str) -> SACAgent:
    """A freshly initialised agent for `config`, as training builds it and as a saved run is loaded into."""
    if get_method(config.method).observation == "state":
        return make_state_agent(config.task, action_dim, device, config.sac)
    return make_agent(
        config.method,
        config.image_size,
        config.crop_size,
        action_dim,
        device,
        sac_config=config.sac,
        encoder_config=config.encoder,
        curl_config=config.curl,
        svea_config=config.svea,
        actor_own_head=config.actor_own_head,
    )
