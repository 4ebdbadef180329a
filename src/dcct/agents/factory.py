"""Where agents are assembled, as a run's build step (`dcct.train.build`) asks for them: `make_agent`
for a pixel method, `make_privileged_agent` for its privileged-critic variant, and
`make_acting_networks` for the networks an exported policy loads into. The state oracle's agent is
`dcct.agents.state_sac.make_state_agent`."""

from __future__ import annotations

from typing import Any

import torch

from dcct.agents.asym_sac import AsymmetricSACAgent
from dcct.agents.curl import CurlConfig
from dcct.agents.ibrl import BCActor, IBRLConfig, ImitationProposer
from dcct.agents.networks import Actor, mlp
from dcct.agents.sac import SACAgent
from dcct.agents.sac_config import SACConfig
from dcct.agents.state_sac import make_state_agent
from dcct.agents.strong_augment import StrongAugmentation
from dcct.agents.svea import SVEAAgent, SVEAConfig
from dcct.data.augment import center_crop, random_crop, random_shift
from dcct.envs.tasks import action_dim as fetch_action_dim
from dcct.errors import DcctError
from dcct.methods import MethodSpec, require_pixels
from dcct.models.base import Encoder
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
    strong = _strong_augmentation(spec, svea, obs_image_size, device, saliency, augment_generator)
    ibrl = None
    if ibrl_config is not None and ibrl_config.enabled:
        ibrl = _imitation(spec, crop_size, action_dim, device, encoder_config, sac_config, ibrl_config)
    agent = SVEAAgent if spec.rl == "svea" else SACAgent
    return agent(
        encoder,
        action_dim,
        crop_size,
        device,
        config=sac_config,
        svea=svea,
        curl=curl,
        actor_own_head=actor_own_head,
        augment_generator=augment_generator,
        strong=strong,
        ibrl=ibrl,
    )


def _strong_augmentation(
    spec: MethodSpec,
    svea: SVEAConfig,
    obs_image_size: int,
    device: torch.device | str,
    saliency: str,
    generator: torch.Generator | None,
) -> StrongAugmentation | None:
    """The strong augmentation `svea.strong` names for the critic's loss (SVEA's own random conv
    for the svea methods), the saliency view made again from the augmented frame when it is
    spectral residual; None when there is none."""
    kinds = svea.strong_kinds(spec.rl == "svea")
    if spec.rl == "svea" and not kinds:
        raise DcctError(f"{spec.name} is SVEA because of its strong augmentation; choose conv or overlay, not none")
    if not kinds:
        return None
    recompute = "saliency" in spec.views and saliency == "spectral_residual"
    return StrongAugmentation(kinds, obs_image_size, device, svea.overlay_alpha, recompute, generator)


def _imitation(
    spec: MethodSpec,
    crop_size: int,
    action_dim: int,
    device: torch.device | str,
    encoder_config: EncoderConfig | None,
    sac_config: SACConfig | None,
    ibrl_config: IBRLConfig,
) -> ImitationProposer:
    """IBRL's BC actor: the method's encoder architecture with its own weights, and a tanh MLP
    head as wide as SAC's."""
    hidden = (sac_config or SACConfig()).hidden_dim
    encoder = make_encoder(spec, crop_size, encoder_config)
    return ImitationProposer(BCActor(encoder, mlp(encoder.feature_dim, hidden, action_dim)).to(device), ibrl_config)


def make_privileged_agent(
    method: MethodSpec,
    task: str,
    crop_size: int,
    device: torch.device | str,
    sac_config: SACConfig,
    encoder_config: EncoderConfig,
    curl_config: CurlConfig,
    augment_generator: torch.Generator | None = None,
    *,
    shift_pad: int,
    actor_rows: str,
    distill_weight: float,
    aux_weight: float,
    actor_demo_rows: int | None,
) -> AsymmetricSACAgent:
    """PRIVILEGED TRAINING: `method`'s pixel encoder and actor, with the `state-sac` oracle for
    `task` as their critic (`dcct.agents.asym_sac`). The pixel views get the method's own weak
    augmentation: SVEA's shift of the centre crop (by `shift_pad`) or the random crop."""
    oracle = make_state_agent(task, fetch_action_dim(), device, sac_config)
    encoder = make_encoder(method, crop_size, encoder_config)
    if method.rl == "svea":  # SVEA's actor sees the shifted centre crop; its strong views were the critic's

        def augment(obs: Any) -> dict[str, torch.Tensor]:
            return random_shift(center_crop(obs, crop_size), shift_pad, augment_generator)
    else:

        def augment(obs: Any) -> dict[str, torch.Tensor]:
            return random_crop(obs, crop_size, augment_generator)

    return AsymmetricSACAgent(
        encoder,
        oracle,
        crop_size,
        augment,
        device,
        sac_config,
        curl_config if method.pretrain else None,
        augment_generator,
        actor_rows=actor_rows,
        distill_weight=distill_weight,
        aux_weight=aux_weight,
        actor_demo_rows=actor_demo_rows,
    )


def make_acting_networks(
    method: MethodSpec, crop_size: int, encoder_config: EncoderConfig, sac_config: SACConfig, action_dim: int
) -> tuple[Encoder, Actor]:
    """The networks a deployed policy acts through, untrained: `method`'s encoder for `crop_size`
    crops and the actor over its features (`dcct.load_policy` loads an exported policy into them)."""
    encoder = make_encoder(method, crop_size, encoder_config)
    sac = sac_config
    return encoder, Actor(encoder.feature_dim, action_dim, sac.hidden_dim, sac.log_std_min, sac.log_std_max)
