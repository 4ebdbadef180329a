"""PRIVILEGED TRAINING: a pixel actor trained against a critic that reads Fetch's state (asymmetric
actor-critic, Pinto et al. 2017). Not a method of the paper: a labelled variant of every pixel method.

Two halves, each with its own data:
- The critic half is the `state-sac` oracle, whole: twin Q heads on the standardised state vector
  (observation ++ desired goal), its own state actor for the Bellman targets, the temperature, HER
  on the state goal and the Q-filtered BC term. It updates exactly as the oracle does, on the state
  entries of every batch row, relabelled ones included.
- The deployed half is the method's pixel encoder and an actor on its features. The actor loss,
  alpha * log pi(a|o) - min Q(s, g, a) at a = pi(o), with the recipe's Q-filtered BC on the demo
  rows, trains both, since the critic has no encoder of its own here. It asks the critic only about
  the goal that a row's pixels show: by default it uses only the rows that were not relabelled
  (`actor_rows="unrelabelled"`); `actor_rows="all"` uses every row, with the critic asked at the
  row's own episode goal (`Batch.own_goal_obs`). `distill_weight` > 0 adds a pull toward the
  oracle's state actor's mean action on the same rows (a student-teacher term, DAgger-style, since
  the rows are the pixel actor's own). `aux_weight` > 0 adds a linear head on the encoder's features
  that regresses the critic's standardised state at the row's own goal (an auxiliary task that asks
  the pixels for the block's and the goal's positions in so many numbers). CURL pretrains the
  encoder on the demos, with an EMA key encoder of its own.

The Bellman targets take the next action from the state actor, not from the pixel actor: a
relabelled row asks for the value of pursuing a goal its frames do not show, which only a policy
that reads the goal can answer. So the critic is the oracle's Q, and the pixel actor climbs it.
Acting, evaluation and export read the pixel views only (`views`); nothing there reads state.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import torch
from torch import Tensor

from dcct.agents.curl import Curl, CurlConfig
from dcct.agents.networks import Actor
from dcct.agents.optim import adam
from dcct.agents.precision import encode
from dcct.agents.sac import _frozen, observation_batch
from dcct.agents.sac_config import SACConfig
from dcct.agents.state_sac import StateSACAgent
from dcct.data.augment import center_crop
from dcct.data.batch import Batch
from dcct.errors import DcctError
from dcct.models.base import Encoder

Obs = Mapping[str, Tensor]
Augment = Callable[[Obs], dict[str, Tensor]]

#: Which batch rows train the pixel actor (`TrainConfig.privileged.actor_rows`, the module docstring).
ACTOR_ROWS = ("unrelabelled", "all")


class AsymmetricSACAgent:
    """A pixel actor (`encoder`, `actor`) and the state oracle (`oracle`) as its critic.

    augment: the weak augmentation of the pixel views in training (the method's own: random crop,
        or SVEA's shift); acting takes the centre crop.
    actor_rows: `unrelabelled` or `all`, the rows that train the pixel actor (module docstring).
    distill_weight: weight of the pull toward the state actor's action, scaled by mean |Q| (0: off).
    aux_weight: weight of the state-regression term on the encoder's features, scaled by mean |Q| (0: off).
    actor_demo_rows: at most this many of a batch's demo rows train the pixel actor, the first ones
        (drawn at random already; None: all of them). The online rows all stay.
    """

    def __init__(
        self,
        encoder: Encoder,
        oracle: StateSACAgent,
        crop_size: int,
        augment: Augment,
        device: torch.device | str = "cpu",
        config: SACConfig | None = None,
        curl: CurlConfig | None = None,
        augment_generator: torch.Generator | None = None,
        actor_rows: str = "unrelabelled",
        distill_weight: float = 0.0,
        aux_weight: float = 0.0,
        actor_demo_rows: int | None = None,
    ):
        if actor_rows not in ACTOR_ROWS:
            raise DcctError(f"actor_rows {actor_rows!r} is unknown; choose from " + ", ".join(ACTOR_ROWS))
        if actor_demo_rows is not None and actor_demo_rows < 0:
            raise DcctError(f"actor_demo_rows must be >= 0 or None (all), got {actor_demo_rows}")
        self.actor_rows = actor_rows
        self.actor_demo_rows = actor_demo_rows
        self.distill_weight = distill_weight
        self.aux_weight = aux_weight
        self.config = config = config if config is not None else SACConfig()
        self.device = torch.device(device)
        self.oracle = oracle
        self.action_dim = oracle.action_dim
        self.crop_size = crop_size
        self.views = tuple(encoder.views)
        self.state_views = tuple(oracle.views)
        self.augment_generator = augment_generator
        self._augment = augment
        self.encoder = encoder.to(self.device)
        # CURL's key encoder. Nothing reads it during RL (no critic has a pixel encoder here), so
        # only CURL's pretraining moves it.
        self.encoder_target = copy.deepcopy(self.encoder).requires_grad_(False)
        self.actor = Actor(
            encoder.feature_dim, self.action_dim, config.hidden_dim, config.log_std_min, config.log_std_max
        ).to(self.device)
        self.aux_head = (
            torch.nn.Linear(encoder.feature_dim, oracle.critic.encoder.feature_dim).to(self.device)
            if aux_weight > 0
            else None
        )
        trained = [*self.encoder.parameters(), *self.actor.parameters()]
        if self.aux_head is not None:
            trained += list(self.aux_head.parameters())
        self.actor_optimizer = adam(trained, lr=config.actor_lr, betas=(config.actor_beta, 0.999))
        # The oracle's optimizers, named here too, so that the divergence guard watches them.
        self.critic_optimizer = oracle.critic_optimizer
        self.state_actor_optimizer = oracle.actor_optimizer
        self.alpha_optimizer = oracle.alpha_optimizer
        self.curl = (
            Curl(self.encoder, self.encoder_target, crop_size, curl, self.device, config.precision, augment_generator)
            if curl is not None
            else None
        )

    # ----------------------------------------------------------------- acting

    def acting_encoder(self) -> Encoder:
        """The encoder the deployed policy acts through (what `dcct export` saves)."""
        return self.encoder

    def acting_view(self, obs: Obs) -> dict[str, Tensor]:
        return center_crop(obs, self.crop_size)

    @torch.inference_mode()
    def act(self, obs: Mapping[str, np.ndarray], eval_mode: bool) -> np.ndarray:
        """Action for one observation from its pixel views alone (any state entries are ignored)."""
        batch = observation_batch(obs, self.views, self.device)
        features = encode(self.encoder, self.acting_view(batch), self.device, self.config.precision)
        policy = self.actor(features)
        action: np.ndarray = (policy.mean if eval_mode else policy.action)[0].cpu().numpy()
        return action

    # ----------------------------------------------------------------- learning

    def update(self, batch: Batch, step: int) -> dict[str, float]:
        """The oracle's update on every row's state, then (on its schedule) the pixel actor's on the
        rows of `actor_rows`, each at the goal its pixels show."""
        metrics = self.oracle.update(batch, step)
        cfg = self.config
        if step % cfg.actor_update_every == 0 and step >= cfg.actor_warmup_updates:
            rows = self._actor_rows(batch)
            if len(rows) > 0:
                pixel = self._update_pixel_actor(batch, self._state_at_own_goal(batch), rows)
                values = torch.stack(list(pixel.values())).detach().float().tolist()  # one device sync
                metrics.update({f"pixel_{k}": v for k, v in zip(pixel, values, strict=True)})
        return metrics

    def _actor_rows(self, batch: Batch) -> Tensor:
        """The batch rows that train the pixel actor: `actor_rows`'s, with at most `actor_demo_rows`
        of the demo rows (the first; the buffer drew them at random)."""
        keep = torch.ones_like(batch.relabelled) if self.actor_rows == "all" else ~batch.relabelled
        if self.actor_demo_rows is not None:
            demo_rank = torch.cumsum(batch.is_demo.long(), 0)  # 1, 2, ... along the demo rows
            keep = keep & (~batch.is_demo | (demo_rank <= self.actor_demo_rows))
        return torch.nonzero(keep).squeeze(1)

    def _state_at_own_goal(self, batch: Batch) -> dict[str, Tensor]:
        """The state views of every row at its own episode's goal: as stored, before relabelling
        (`own_goal_obs` is None only from a buffer that does not relabel)."""
        own = batch.own_goal_obs or {}
        return {v: own.get(v, batch.obs[v]) for v in self.state_views}

    def _update_pixel_actor(self, batch: Batch, state_obs: Obs, rows: Tensor) -> dict[str, Tensor]:
        oracle = self.oracle
        pixels = self._augment({v: batch.obs[v].index_select(0, rows) for v in self.views})
        features = encode(self.encoder, pixels, self.device, self.config.precision)
        policy = self.actor(features)
        with torch.no_grad():
            state = oracle.encode(
                oracle.critic.encoder, {v: state_obs[v].index_select(0, rows) for v in self.state_views}
            )
        with _frozen(oracle.critic.q):  # the actor loss trains the encoder and the actor only
            q = torch.min(*oracle.critic.q(state, policy.action))
        alpha = oracle.alpha.detach()
        loss = (alpha * policy.log_prob - q).mean()
        out: dict[str, Tensor] = {"actor_loss": loss, "entropy": -policy.log_prob.detach().mean(), "q": q.mean()}
        if self.config.bc_weight > 0:
            is_demo, action = batch.is_demo.index_select(0, rows), batch.action.index_select(0, rows)
            bc_loss, out["bc_accepted"] = oracle._bc_loss(state, policy.mean, action, is_demo)
            loss = loss + self.config.bc_weight * q.detach().abs().mean() * bc_loss
            out["bc_loss"] = bc_loss
        if self.distill_weight > 0:
            with torch.no_grad():
                teacher = oracle.actor(state).mean
            distill_loss = (policy.mean - teacher).pow(2).sum(-1).mean()
            loss = loss + self.distill_weight * q.detach().abs().mean() * distill_loss
            out["distill_loss"] = distill_loss
        if self.aux_head is not None:
            aux_loss = (self.aux_head(features.float()) - state).pow(2).mean()
            loss = loss + self.aux_weight * q.detach().abs().mean() * aux_loss
            out["aux_loss"] = aux_loss
        self.actor_optimizer.zero_grad(set_to_none=True)
        torch.autograd.backward(loss)
        self.actor_optimizer.step()
        return out

    # ----------------------------------------------------------------- checkpoints

    def state_dict(self) -> dict[str, Any]:
        return {
            "oracle": self.oracle.state_dict(),
            "encoder": self.encoder.state_dict(),
            "encoder_target": self.encoder_target.state_dict(),
            "actor": self.actor.state_dict(),
            "actor_optimizer": self.actor_optimizer.state_dict(),
            "curl": self.curl.state_dict() if self.curl is not None else None,
            "aux_head": self.aux_head.state_dict() if self.aux_head is not None else None,
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        if "oracle" not in state:
            raise DcctError("checkpoint holds no privileged critic; build the agent with the checkpoint's config")
        for key, name, part in (("curl", "CURL", self.curl), ("aux_head", "the auxiliary head", self.aux_head)):
            if (state.get(key) is None) != (part is None):
                raise DcctError(
                    f"checkpoint and agent disagree on {name}; build the agent with the checkpoint's config"
                )
        self.oracle.load_state_dict(state["oracle"])
        self.encoder.load_state_dict(state["encoder"])
        self.encoder_target.load_state_dict(state["encoder_target"])
        self.actor.load_state_dict(state["actor"])
        self.actor_optimizer.load_state_dict(state["actor_optimizer"])
        if self.curl is not None:
            self.curl.load_state_dict(state["curl"])
        if self.aux_head is not None:
            self.aux_head.load_state_dict(state["aux_head"])
