"""`make_agent`: the agent of a pixel method, with its encoder, as the training loop builds it."""

from __future__ import annotations

import torch

from dcct.agents.curl import CurlConfig
from dcct.agents.sac import SACAgent, SACConfig
from dcct.agents.svea import SVEAAgent, SVEAConfig
from dcct.errors import DcctError
from dcct.methods import get_method
from dcct.models.config import EncoderConfig
from dcct.models.factory import make_encoder


def make_agent(
    method: str,
    obs_image_size: int,
    crop_size: int,
    action_dim: int,
    device: torch.device | str = "cpu",
    sac_config: SACConfig | None = None,
    encoder_config: EncoderConfig | None = None,
    curl_config: CurlConfig | None = None,
    svea_config: SVEAConfig | None = None,
    actor_own_head: bool | None = None,
) -> SACAgent:
    """The agent of `method` (a name in `dcct.methods.METHODS`), with its encoder built for `crop_size`.

    SAC methods that pretrain get a CURL module (`curl_config`, default `CurlConfig()`); SVEA
    methods get an `SVEAAgent` (`svea_config`, default `SVEAConfig()`). `actor_own_head` None wires
    the actor as the method does (`MethodSpec.actor_own_head`); True or False overrides it.
    """
    spec = get_method(method)
    if spec.observation != "pixels":
        raise DcctError(
            f"{method} acts on Fetch's state vector, not pixels; build it with dcct.agents.state_sac.make_state_agent"
        )
    if not 0 < crop_size <= obs_image_size:
        raise DcctError(
            f"crop size {crop_size} must be between 1 and the rendered size {obs_image_size}; lower the crop size"
        )
    encoder = make_encoder(method, crop_size, encoder_config)
    own_head = spec.actor_own_head if actor_own_head is None else actor_own_head
    if spec.rl == "svea":
        return SVEAAgent(
            encoder,
            action_dim,
            crop_size,
            device,
            sac_config,
            svea_config,
            curl_config,
            actor_own_head=own_head,
        )
    if curl_config is None and spec.pretrain:
        curl_config = CurlConfig()
    return SACAgent(encoder, action_dim, crop_size, device, sac_config, curl_config, actor_own_head=own_head)
