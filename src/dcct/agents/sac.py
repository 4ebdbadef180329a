"""SAC from pixels with random-crop augmentation (paper eqs. 3-5, FERM's recipe).

The critic owns the encoder, and only the critic loss (and CURL, when on) trains it. The actor is
an MLP on the critic encoder's features, detached (DrQ-v2's wiring); with `actor_own_head` it has
its own Linear -> LayerNorm head over the critic's detached trunk, recomputed after the critic
step (FERM's, CURL's and SVEA's wiring). Targets are EMAs of the critic: the Q heads
with `critic_tau`, the encoder with `encoder_tau`. Images reach `update` as uint8 at the rendered
size; the agent crops them on the device.
"""

from __future__ import annotations

import contextlib
import copy
import math
from collections.abc import Iterator, Mapping
from typing import Any, NamedTuple

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn

from dcct.agents.curl import Curl, CurlConfig
from dcct.agents.ema import ema_update
from dcct.agents.ibrl import ImitationProposer, take_higher
from dcct.agents.networks import Actor, Critic
from dcct.agents.optim import adam
from dcct.agents.precision import autocast, encode
from dcct.agents.sac_config import SACConfig
from dcct.agents.strong_augment import StrongAugmentation, SVEAConfig
from dcct.data.augment import center_crop, crop_at, crop_offsets
from dcct.data.batch import Batch
from dcct.data.pixels import to_unit_float
from dcct.errors import DcctError
from dcct.models.base import Encoder, SplitEncoder
from dcct.models.cnn import init_rl_weights

Obs = Mapping[str, Tensor]
Window = tuple[Tensor, ...]
"""The random part of a batch's weak augmentation (`SACAgent.draw_window`): a crop's or a shift's corners."""


def soft_bellman_target(
    reward: Tensor,
    discount: Tensor | float,
    next_q1: Tensor,
    next_q2: Tensor,
    next_log_prob: Tensor,
    alpha: Tensor | float,
) -> Tensor:
    """The soft Bellman target r + discount * (min(Q1*, Q2*)(o', a') - alpha * log pi(a'|o')) (eqs. 3-4).

    `discount` is gamma * (1 - d): zero where the episode terminated.
    """
    return reward + discount * (torch.min(next_q1, next_q2) - alpha * next_log_prob)


def observation_batch(obs: Mapping[str, np.ndarray], views: tuple[str, ...], device: torch.device) -> dict[str, Tensor]:
    """One observation's `views` (uint8 CHW each) as a batch of one on `device`; other entries are ignored."""
    missing = [v for v in views if v not in obs]
    if missing:
        raise DcctError(f"observation lacks the {missing[0]!r} view the encoder needs ({', '.join(views)})")
    return {v: torch.from_numpy(np.ascontiguousarray(obs[v])).to(device).unsqueeze(0) for v in views}


class CriticLoss(NamedTuple):
    loss: Tensor
    features: Tensor
    """Encoder features of the (weakly augmented) obs, still attached to the graph."""
    q1: Tensor
    q2: Tensor


@contextlib.contextmanager
def _frozen(module: nn.Module) -> Iterator[None]:
    """No weight gradients for `module` inside the block (gradients still flow through it)."""
    flags = [p.requires_grad for p in module.parameters()]
    module.requires_grad_(False)
    try:
        yield
    finally:
        for p, flag in zip(module.parameters(), flags, strict=True):
            p.requires_grad_(flag)


def _own_head(encoder: Encoder) -> nn.Module:
    """A copy of `encoder`'s head, freshly initialised: the actor's own head over the critic's trunk."""
    if not isinstance(encoder, SplitEncoder):
        raise DcctError(f"{type(encoder).__name__} has no trunk/head split; an actor head of its own needs one")
    head = copy.deepcopy(encoder.head)
    head.apply(init_rl_weights)
    return head


class SACAgent:
    """SAC + random crop (+ optional CURL). API: `act(obs, eval_mode)` and `update(batch, step)`.

    encoder: built for `crop_size` images (it sees crops), e.g. by `dcct.models.make_encoder`.
    curl: when given, a CURL module on the critic's encoder is built for pretraining (see
        `dcct.agents.curl.Curl.pretrain`) and, with `curl.during_rl`, as an auxiliary loss in `update`.
    actor_own_head: give the actor its own copy of the encoder's head (a `SplitEncoder`), freshly
        initialised, over the critic's detached trunk.
    augment_generator: the random stream of the training augmentation and of CURL's crops (None:
        torch's global one).
    strong: a strong augmentation for the critic's loss in SVEA's scheme (None: off), weighted by
        `svea` (`dcct.agents.svea.SVEAConfig`, default SVEA's weights).
    ibrl: IBRL's BC actor (`dcct.agents.ibrl`; None: off). Once it is frozen, it proposes an action
        beside the RL actor's, in `act` and in the Bellman target, and the target critic picks.
    """

    def __init__(
        self,
        encoder: Encoder,
        action_dim: int,
        crop_size: int,
        device: torch.device | str = "cpu",
        config: SACConfig | None = None,
        curl: CurlConfig | None = None,
        actor_own_head: bool = False,
        augment_generator: torch.Generator | None = None,
        strong: StrongAugmentation | None = None,
        svea: SVEAConfig | None = None,
        ibrl: ImitationProposer | None = None,
    ):
        self.config = config = config if config is not None else SACConfig()
        self.strong = strong
        self.ibrl = ibrl
        self.svea = svea if svea is not None else SVEAConfig()
        self.device = torch.device(device)
        self.action_dim = action_dim
        self.crop_size = crop_size
        self.views = tuple(encoder.views)
        self.augment_generator = augment_generator

        self.critic = Critic(encoder, action_dim, config.hidden_dim, config.critic_layer_norm).to(self.device)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        if config.compile:
            self.critic.encoder.compile()
            self.critic_target.encoder.compile()
        self.actor = Actor(
            encoder.feature_dim, action_dim, config.hidden_dim, config.log_std_min, config.log_std_max
        ).to(self.device)
        self.actor_head = _own_head(encoder) if actor_own_head else None
        self.log_alpha = torch.tensor(math.log(config.init_temperature), device=self.device, requires_grad=True)
        self.target_entropy = -float(action_dim) if config.target_entropy is None else config.target_entropy
        self.actor_optimizer, self.critic_optimizer, self.alpha_optimizer = self._optimizers()
        # CURL's key encoder is the critic's target encoder: both are EMAs of the same encoder.
        self.curl = (
            Curl(
                self.critic.encoder,
                self.critic_target.encoder,
                crop_size,
                curl,
                self.device,
                config.precision,
                augment_generator,
            )
            if curl is not None
            else None
        )

    def _optimizers(self) -> tuple[torch.optim.Adam, torch.optim.Adam, torch.optim.Adam]:
        """Adam for the actor (and its own head), the critic (with the encoder) and the temperature."""
        config = self.config
        actor_params = [
            *self.actor.parameters(),
            *(self.actor_head.parameters() if self.actor_head is not None else ()),
        ]
        return (
            adam(actor_params, lr=config.actor_lr, betas=(config.actor_beta, 0.999)),
            adam(self.critic.parameters(), lr=config.critic_lr, betas=(config.critic_beta, 0.999)),
            adam([self.log_alpha], lr=config.alpha_lr, betas=(config.alpha_beta, 0.999)),
        )

    @property
    def alpha(self) -> Tensor:
        return self.log_alpha.exp()

    def encode(self, encoder: Encoder, obs: Obs) -> Tensor:
        """Features of `obs` from `encoder` (the critic's or its target), in the configured precision, as fp32."""
        return encode(encoder, obs, self.device, self.config.precision)

    def actor_features(self, obs: Obs) -> Tensor:
        """What the actor reads of `obs`: the critic encoder's features, detached, or, with the actor's
        own head, that head (with its gradients) over the critic's detached trunk."""
        if self.actor_head is None:
            return self.encode(self.critic.encoder, obs).detach()
        encoder = self.critic.encoder
        assert isinstance(encoder, SplitEncoder)
        with torch.no_grad(), autocast(self.device, self.config.precision):
            trunk = encoder.trunk(obs)
        with autocast(self.device, self.config.precision):
            return self.actor_head(trunk).float()

    def actor_and_critic_features(self, obs: Obs) -> tuple[Tensor, Tensor]:
        """(what the actor reads, the critic's features) of `obs`, the trunk run once; no gradients
        into the critic's encoder, while the actor's own head keeps its gradients."""
        if self.actor_head is None:
            features = self.actor_features(obs)
            return features, features
        encoder = self.critic.encoder
        assert isinstance(encoder, SplitEncoder)
        with torch.no_grad(), autocast(self.device, self.config.precision):
            trunk = encoder.trunk(obs)
            critic_features = encoder.head(trunk).float()
        with autocast(self.device, self.config.precision):
            return self.actor_head(trunk).float(), critic_features

    def acting_encoder(self) -> Encoder:
        """The encoder the actor acts through, as one module: the critic's, or, with the actor's own
        head, a copy of it whose head holds the actor's head weights (what `dcct export` saves)."""
        if self.actor_head is None:
            return self.critic.encoder
        encoder = copy.deepcopy(self.critic.encoder)
        assert isinstance(encoder, SplitEncoder)
        encoder.head.load_state_dict(self.actor_head.state_dict())
        return encoder

    # ----------------------------------------------------------------- acting

    def draw_window(self, obs: Obs) -> Window:
        """The random part of the training augmentation for a batch at the rendered size: the crop's
        corners (top, left)."""
        b, _, h, w = next(iter(obs.values())).shape
        return crop_offsets(b, (h, w), self.crop_size, self.device, self.augment_generator)

    def cut_window(self, obs: Obs, window: Window) -> dict[str, Tensor]:
        """The training augmentation at a drawn `window`: the `crop_size` crop there, for every view."""
        top, left = window
        return crop_at(obs, top, left, self.crop_size)

    def augment(self, obs: Obs) -> dict[str, Tensor]:
        """Training augmentation of a uint8 batch at the rendered size (random crop to `crop_size`);
        uint8 stays uint8."""
        return self.cut_window(obs, self.draw_window(obs))

    def acting_view(self, obs: Obs) -> dict[str, Tensor]:
        """What the policy sees when acting (in training and in evaluation alike): the centre crop."""
        return center_crop(obs, self.crop_size)

    @torch.inference_mode()
    def act(self, obs: Mapping[str, np.ndarray], eval_mode: bool) -> np.ndarray:
        """Action for one observation (view -> uint8 CHW): the mean if `eval_mode`, else a sample."""
        view = self.acting_view(observation_batch(obs, self.views, self.device))
        policy = self.actor(self.actor_features(view))
        action = policy.mean if eval_mode else policy.action
        if self.ibrl is not None and self.ibrl.frozen:
            proposal = self.ibrl.propose(view)
            features = self.encode(self.critic_target.encoder, view)
            q_rl, q_bc = (torch.min(*self.critic_target.q(features, a)) for a in (action, proposal))
            action = torch.where(take_higher(q_rl, q_bc), proposal, action)
        return action[0].cpu().numpy()

    @torch.inference_mode()
    def imitation_action(self, obs: Mapping[str, np.ndarray]) -> np.ndarray:
        """IBRL's BC actor's action for one observation (its warm-up steps)."""
        if self.ibrl is None:
            raise DcctError("this agent has no BC actor; build it with IBRL on")
        return self.ibrl.propose(self.acting_view(observation_batch(obs, self.views, self.device)))[0].cpu().numpy()

    # ----------------------------------------------------------------- learning

    def update(self, batch: Batch, step: int) -> dict[str, float]:
        """One SAC update (critic; actor and alpha and targets on their schedule; CURL if on)."""
        cfg = self.config
        frames = {v: batch.obs[v] for v in self.views}
        window = self.draw_window(frames)
        obs = self.cut_window(frames, window)
        next_obs = self.augment({v: batch.next_obs[v] for v in self.views})
        metrics: dict[str, Tensor] = {"batch_reward": batch.reward.mean()}

        with torch.no_grad():
            target_q, bc_taken = self._target_q(next_obs, batch.reward, batch.discount)
        if bc_taken is not None:
            metrics["ibrl_bc_share"] = bc_taken.float().mean()
        strong = None if self.strong is None else self.cut_window(self.strong(frames), window)
        critic = self._critic_loss(obs, batch.action, target_q, strong)
        self.critic_optimizer.zero_grad(set_to_none=True)
        torch.autograd.backward(critic.loss)
        self.critic_optimizer.step()
        metrics.update(critic_loss=critic.loss, q1=critic.q1.mean(), q2=critic.q2.mean(), target_q=target_q.mean())

        if step % cfg.actor_update_every == 0 and step >= cfg.actor_warmup_updates:
            if self.actor_head is None:  # DrQ-v2: reuse this crop's features, computed once for the critic
                actor_features = critic_features = critic.features.detach()
            else:  # FERM/SVEA: recomputed after the critic step, the actor through its own head
                actor_features, critic_features = self.actor_and_critic_features(obs)
            metrics.update(self._update_actor_and_alpha(actor_features, critic_features, batch.action, batch.is_demo))
        if step % cfg.target_update_every == 0:
            self.update_targets()
        if self.curl is not None and self.curl.config.during_rl and step % self.curl.config.update_every == 0:
            metrics["curl_loss"] = self.curl.update({v: batch.obs[v] for v in self.views}, ema=False)

        names = list(metrics)
        values = torch.stack([metrics[k].detach().float() for k in names]).tolist()  # one device sync
        return dict(zip(names, values, strict=True))

    def _target_q(self, next_obs: Obs, reward: Tensor, discount: Tensor) -> tuple[Tensor, Tensor | None]:
        """The TD target, and with IBRL on, where it took the BC proposal ((B, 1) bool; else None).
        `discount` is the batch's bootstrap factor, gamma^m * (1 - d) (`Batch.discount`)."""
        next_policy = self.actor(self.actor_features(next_obs))
        features = self.encode(self.critic_target.encoder, next_obs)
        next_q1, next_q2 = self.critic_target.q(features, next_policy.action)
        target = soft_bellman_target(reward, discount, next_q1, next_q2, next_policy.log_prob, self.alpha)
        bc_taken = None
        if self.ibrl is not None and self.ibrl.frozen:  # the BC proposal where the target critic rates it higher
            q_bc = torch.min(*self.critic_target.q(features, self.ibrl.propose(next_obs)))
            bc_taken = take_higher(torch.min(next_q1, next_q2), q_bc)
            target = torch.where(bc_taken, reward + discount * q_bc, target)
        if self.config.clip_target_q:
            target = target.clamp(-1.0 / (1.0 - self.config.discount), 0.0)
        return target, bc_taken

    def _critic_loss(self, obs: Obs, action: Tensor, target_q: Tensor, strong: Obs | None = None) -> CriticLoss:
        """Eq. 3 summed over both heads; with `strong` views, SVEA's clean_weight * L(obs) +
        aug_weight * L(strong), both against the same target."""
        if strong is None:
            features = self.encode(self.critic.encoder, obs)
            q1, q2 = self.critic.q(features, action)
            loss = F.mse_loss(q1, target_q) + F.mse_loss(q2, target_q)
            return CriticLoss(loss, features, q1, q2)
        batch = action.shape[0]
        # One encoder pass over [clean; augmented]: the encoders are per-sample (no batch norm).
        both = {v: torch.cat([to_unit_float(obs[v]), strong[v]]) for v in obs}
        features = self.encode(self.critic.encoder, both)
        q1, q2 = self.critic.q(features, action.repeat(2, 1))
        targets = target_q.repeat(2, 1)

        def branch_loss(part: slice) -> Tensor:
            return F.mse_loss(q1[part], targets[part]) + F.mse_loss(q2[part], targets[part])

        clean, augmented = slice(0, batch), slice(batch, 2 * batch)
        loss = self.svea.clean_weight * branch_loss(clean) + self.svea.aug_weight * branch_loss(augmented)
        return CriticLoss(loss, features[clean], q1[clean], q2[clean])

    def _update_actor_and_alpha(
        self, actor_features: Tensor, critic_features: Tensor, action: Tensor, is_demo: Tensor
    ) -> dict[str, Tensor]:
        """Eq. 5 (plus BC when on). `actor_features` feed the policy, `critic_features` the Q heads."""
        policy = self.actor(actor_features)
        with _frozen(self.critic.q):  # the actor loss trains the actor only
            q1, q2 = self.critic.q(critic_features, policy.action)
        q = torch.min(q1, q2)
        actor_loss = (self.alpha.detach() * policy.log_prob - q).mean()  # eq. 5, negated
        bc: dict[str, Tensor] = {}
        if self.config.bc_weight > 0:
            bc_loss, bc["bc_accepted"] = self._bc_loss(critic_features, policy.mean, action, is_demo)
            actor_loss = actor_loss + self.config.bc_weight * q.detach().abs().mean() * bc_loss
            bc["bc_loss"] = bc_loss
        self.actor_optimizer.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_optimizer.step()

        log_prob = policy.log_prob.detach()
        alpha_loss = (self.alpha * (-log_prob - self.target_entropy)).mean()
        self.alpha_optimizer.zero_grad(set_to_none=True)
        alpha_loss.backward()
        self.alpha_optimizer.step()
        return {
            "actor_loss": actor_loss,
            "alpha_loss": alpha_loss,
            "alpha": self.alpha,
            "entropy": -log_prob.mean(),
            **bc,
        }

    def _bc_loss(
        self, features: Tensor, policy_action: Tensor, action: Tensor, is_demo: Tensor
    ) -> tuple[Tensor, Tensor]:
        """Mean squared error to the demo actions over the batch's demo rows (zero where none pass),
        and the share of demo rows that passed the Q-filter. No per-row branching: a mask."""
        mask = is_demo.float().unsqueeze(1)
        if self.config.bc_q_filter:
            with torch.no_grad():
                demo_q = torch.min(*self.critic.q(features, action))
                policy_q = torch.min(*self.critic.q(features, policy_action))
            mask = mask * (demo_q > policy_q).float()
        squared = (policy_action - action).pow(2).sum(-1, keepdim=True)
        demos = is_demo.float().sum().clamp(min=1.0)
        return (mask * squared).sum() / demos, mask.sum() / demos

    def bc_pretrain_step(self, batch: Batch) -> float:
        """One actor step on ||pi(o) - a||^2 over `batch` (demo transitions), the deterministic action
        on augmented views. The critic's encoder is not trained (its output is detached)."""
        actor_features = self.actor_features(self.augment({v: batch.obs[v] for v in self.views}))
        loss = (self.actor(actor_features).mean - batch.action).pow(2).sum(-1).mean()
        self.actor_optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.actor_optimizer.step()
        return loss.item()

    def update_targets(self) -> None:
        """EMA of the critic into its target: Q heads at `critic_tau`, encoder at `encoder_tau`."""
        ema_update(self.critic.q, self.critic_target.q, self.config.critic_tau)
        ema_update(self.critic.encoder, self.critic_target.encoder, self.config.encoder_tau)

    # ----------------------------------------------------------------- checkpoints

    def state_dict(self) -> dict[str, Any]:
        """Weights, temperature and optimizer states (CURL's too, when present)."""
        return {
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "critic_target": self.critic_target.state_dict(),
            "actor_head": self.actor_head.state_dict() if self.actor_head is not None else None,
            "log_alpha": self.log_alpha.detach().clone(),
            "actor_optimizer": self.actor_optimizer.state_dict(),
            "critic_optimizer": self.critic_optimizer.state_dict(),
            "alpha_optimizer": self.alpha_optimizer.state_dict(),
            "curl": self.curl.state_dict() if self.curl is not None else None,
            "ibrl": self.ibrl.state_dict() if self.ibrl is not None else None,
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.critic_target.load_state_dict(state["critic_target"])
        if (state.get("actor_head") is None) != (self.actor_head is None):
            raise DcctError(
                "checkpoint and agent disagree on the actor's own head; build the agent with the checkpoint's method"
            )
        if self.actor_head is not None:
            self.actor_head.load_state_dict(state["actor_head"])
        with torch.no_grad():
            self.log_alpha.copy_(state["log_alpha"])
        self.actor_optimizer.load_state_dict(state["actor_optimizer"])
        self.critic_optimizer.load_state_dict(state["critic_optimizer"])
        self.alpha_optimizer.load_state_dict(state["alpha_optimizer"])
        # A checkpoint may hold a CURL module this agent lacks: SVEA agents used to build one that
        # nothing trained. The reverse means another method.
        if self.curl is not None and state.get("curl") is None:
            raise DcctError("checkpoint and agent disagree on CURL; build the agent with the checkpoint's method")
        if self.curl is not None:
            self.curl.load_state_dict(state["curl"])
        if (state.get("ibrl") is None) != (self.ibrl is None):
            raise DcctError(
                "checkpoint and agent disagree on IBRL's BC actor; build the agent with the checkpoint's config"
            )
        if self.ibrl is not None:
            self.ibrl.load_state_dict(state["ibrl"])
