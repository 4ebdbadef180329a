"""`make_agent`: the agent of a pixel method, with its encoder, as a run's build step makes it."""

from __future__ import annotations

import torch

from dcct.agents.curl import CurlConfig
from dcct.agents.ibrl import BCActor, IBRLConfig, ImitationProposer
from dcct.agents.networks import mlp
from dcct.agents.sac import SACAgent
from dcct.agents.sac_config import SACConfig
from dcct.agents.strong_augment import StrongAugmentation
from dcct.agents.svea import SVEAAgent, SVEAConfig
from dcct.errors import DcctError
from dcct.methods import MethodSpec, require_pixels
from dcct.models.config import EncoderConfig
from dcct.models.factory import make_encoder


def make_agent(
    method: MethodSpec,
    obs_image_size: int,
    crop_size: int,
    action_dim: int,
    device: torch.device | str = "cpu",
    sac_config: SACConfig | None = None,
    encoder_config: EncoderConfig | None = None,
    curl_config: CurlConfig | None = None,
    svea_config: SVEAConfig | None = None,
    *,
    actor_own_head: bool,
    augment_generator: torch.Generator | None = None,
    saliency: str = "spectral_residual",
    ibrl_config: IBRLConfig | None = None,
) -> SACAgent:
    """The agent of `method` (a pixel method of `dcct.methods.METHODS`), with its encoder built for `crop_size`.

    Methods that pretrain get a CURL module (`curl_config`, default `CurlConfig()`); the others get
    none, whatever `curl_config` says. SVEA methods get an `SVEAAgent` (`svea_config`, default
    `SVEAConfig()`); any method gets the strong augmentation `svea_config.strong` names (the saliency
    view made again from the augmented frame when `saliency` is spectral residual). With
    `ibrl_config.enabled`, IBRL's BC actor: the method's encoder architecture with its own weights,
    and a tanh MLP head as wide as SAC's. `actor_own_head`
    wires the actor (`TrainConfig.actor_own_head`); `augment_generator` is the random stream of the
    augmentation and of CURL's crops.
    """
    spec = require_pixels(method, "make_agent")
    if not 0 < crop_size <= obs_image_size:
        raise DcctError(
            f"crop size {crop_size} must be between 1 and the rendered size {obs_image_size}; lower the crop size"
        )
    encoder = make_encoder(method, crop_size, encoder_config)
    curl = (curl_config if curl_config is not None else CurlConfig()) if spec.pretrain else None
    svea = svea_config if svea_config is not None else SVEAConfig()
    kinds = svea.strong_kinds(spec.rl == "svea")
    if spec.rl == "svea" and not kinds:
        raise DcctError(f"{spec.name} is SVEA because of its strong augmentation; choose conv or overlay, not none")
    strong = None
    if kinds:
        recompute = "saliency" in spec.views and saliency == "spectral_residual"
        strong = StrongAugmentation(kinds, obs_image_size, device, svea.overlay_alpha, recompute, augment_generator)
    ibrl = None
    if ibrl_config is not None and ibrl_config.enabled:
        hidden = (sac_config or SACConfig()).hidden_dim
        bc_encoder = make_encoder(method, crop_size, encoder_config)
        bc_actor = BCActor(bc_encoder, mlp(bc_encoder.feature_dim, hidden, action_dim)).to(device)
        ibrl = ImitationProposer(bc_actor, ibrl_config)
    if spec.rl == "svea":
        return SVEAAgent(
            encoder,
            action_dim,
            crop_size,
            device,
            sac_config,
            svea,
            curl,
            actor_own_head=actor_own_head,
            augment_generator=augment_generator,
            strong=strong,
            ibrl=ibrl,
        )
    return SACAgent(
        encoder,
        action_dim,
        crop_size,
        device,
        sac_config,
        curl,
        actor_own_head=actor_own_head,
        augment_generator=augment_generator,
        strong=strong,
        svea=svea,
        ibrl=ibrl,
    )
