"""Agents: SAC with random crop, CURL pretraining, SVEA. API: `act(obs, eval_mode)`, `update(batch, step)`."""

from dcct.agents.curl import Curl, CurlConfig, info_nce
from dcct.agents.ema import ema_update
from dcct.agents.factory import make_agent
from dcct.agents.networks import Actor, Critic
from dcct.agents.sac import SACAgent, soft_bellman_target
from dcct.agents.sac_config import SACConfig
from dcct.agents.svea import SVEAAgent, SVEAConfig

__all__ = [
    "Actor",
    "Critic",
    "Curl",
    "CurlConfig",
    "SACAgent",
    "SACConfig",
    "SVEAAgent",
    "SVEAConfig",
    "ema_update",
    "info_nce",
    "make_agent",
    "soft_bellman_target",
]
