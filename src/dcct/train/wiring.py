"""How observations reach the networks: one small implementation per way, chosen by `dcct.train.build`.

A wiring makes the parts of a run that depend on what the agent observes: its envs, its replay
buffer, its demos and its agent. The training loop, the evaluation and the policy loaders only call
these methods, so a new way of observing is one more class here, not a branch through them.

- `PixelWiring`, every method of the paper: rendered views stored as uint8, an image encoder.
- `StateWiring`, the `state-sac` oracle (PRIVILEGED): Fetch's state vector stored as float32, goals
  relabelled in hindsight, nothing rendered.
- `PrivilegedCriticWiring`, the `<method>-asym` variant (PRIVILEGED TRAINING): the method's pixel
  actor, trained against the oracle as its critic; both are stored, the deployed actor reads pixels.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, Protocol

import numpy as np
import torch

from dcct.agents.asym_sac import AsymmetricSACAgent
from dcct.agents.factory import make_agent, make_privileged_agent
from dcct.agents.protocol import Agent
from dcct.agents.sac import SACAgent
from dcct.agents.state_sac import StateSACAgent, make_state_agent
from dcct.data.demos import Demos, load_demos, record_demos, record_state_demos, save_demos
from dcct.data.frames import observation_shapes
from dcct.data.her import HindsightGoals
from dcct.data.replay import ReplayBuffer
from dcct.envs.tasks import ACHIEVED_VIEW, GOAL_DIM, STATE_VIEW, SUCCESS_THRESHOLD, action_dim, state_shapes
from dcct.envs.threaded import ThreadedEnv
from dcct.errors import DcctError
from dcct.methods import MethodSpec
from dcct.train.config import TrainConfig
from dcct.train.seeds import DEMO_SEED_BASE
from dcct.views import ALL_VIEWS

if TYPE_CHECKING:
    from dcct.envs.fetch_pixels import FetchPixelsEnv
    from dcct.envs.fetch_state import FetchStateEnv

#: The file a run records its pixel demos into, so that a restart before the first checkpoint reuses them.
DEMO_FILE = "demos.npz"


class RunEnv(Protocol):
    """What the loop and the evaluation use of an env (`FetchPixelsEnv`, `FetchStateEnv`, `ThreadedEnv`)."""

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]: ...

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]: ...

    def get_state(self) -> dict[str, Any]: ...

    def set_state(self, state: dict[str, Any]) -> dict[str, np.ndarray] | None: ...

    def close(self) -> None: ...


class ObservationWiring(Protocol):
    """The observation-dependent parts of a run."""

    name: ClassVar[str]
    """How results name the wiring: `pixels` or `state`."""
    renders: ClassVar[bool]
    """Whether the envs render frames, so that evaluation can save videos and perturb the cameras."""

    @property
    def train_fields(self) -> tuple[str, ...]:
        """train.csv columns of this wiring's own, after every run's (`dcct.train.run_dir.TRAIN_FIELDS`)."""
        ...

    def make_agent(self, device: torch.device, augment_generator: torch.Generator | None = None) -> Agent: ...

    def make_buffer(self, device: torch.device, seed: np.random.SeedSequence) -> ReplayBuffer: ...

    def make_train_env(self) -> RunEnv: ...

    def make_eval_env(self) -> RunEnv: ...

    def load_demo_file(self) -> None:
        """Read and check a user's demo file now, before the run writes anything."""

    def demos(self, run_dir: Path) -> Demos:
        """The run's demonstrations (recorded, or loaded)."""

    def fit_to_demos(self, agent: Any, demos: Demos) -> None:
        """Whatever the agent learns from the demos before any update (input statistics)."""


def replay_buffer(
    config: TrainConfig,
    shapes: dict[str, tuple[int, ...]],
    device: torch.device,
    seed: np.random.SeedSequence,
    **options: Any,
) -> ReplayBuffer:
    """The run's replay buffer for observations of `shapes`, sized and sampled as `config` says;
    `options` are further `ReplayBuffer` arguments (the observation dtype, hindsight)."""
    return ReplayBuffer(
        shapes,
        action_dim(),
        config.replay_capacity,
        device,
        demo_fraction=config.demo_fraction,
        seed=seed,
        nstep=config.nstep,
        discount=config.sac.discount,
        **options,
    )


def _in_thread_if(overlap: bool, make: Callable[[], Any]) -> RunEnv:
    """`make()`, stepped in a worker thread of its own with `overlap_env`."""
    return ThreadedEnv(make) if overlap else make()


class PixelWiring:
    """The agent sees rendered views; an image encoder turns them into features for actor and critic."""

    name: ClassVar[str] = "pixels"
    renders: ClassVar[bool] = True

    def __init__(self, config: TrainConfig, method: MethodSpec):
        self.config, self.method = config, method
        # IBRL's share of TD targets bootstrapped from the BC proposal: whether the BC actor is used
        # at all. Only IBRL runs have the column, so that the others keep their train.csv header.
        self.train_fields: tuple[str, ...] = ("ibrl_bc_share",) if config.ibrl.enabled else ()
        self._demo_file: Demos | None = None

    def make_agent(self, device: torch.device, augment_generator: torch.Generator | None = None) -> SACAgent:
        cfg = self.config
        return make_agent(
            self.method,
            cfg.image_size,
            cfg.crop_size,
            action_dim(),
            device,
            sac_config=cfg.sac,
            encoder_config=cfg.encoder,
            curl_config=cfg.curl,
            svea_config=cfg.svea,
            actor_own_head=self.method.actor_own_head if cfg.actor_own_head is None else cfg.actor_own_head,
            augment_generator=augment_generator,
            saliency=cfg.saliency,
            ibrl_config=cfg.ibrl,
        )

    def make_buffer(self, device: torch.device, seed: np.random.SeedSequence) -> ReplayBuffer:
        shapes = observation_shapes(self.method.views, self.config.image_size)
        return replay_buffer(self.config, dict(shapes), device, seed)

    def _env(self, views: tuple[str, ...], **options: Any) -> FetchPixelsEnv:
        from dcct.envs import make_env  # here: only a pixel run needs a renderer

        cfg = self.config
        return make_env(
            cfg.task,
            views=views,
            image_size=cfg.image_size,
            saliency=cfg.saliency,
            action_repeat=cfg.action_repeat,
            goal_marker=cfg.goal_marker,
            multisample=cfg.multisample,
            **options,
        )

    def make_train_env(self) -> RunEnv:
        record = self.config.hindsight.rerender  # the episode's physics, to render it again relabelled
        return _in_thread_if(self.config.overlap_env, lambda: self._env(self.method.views, record_episodes=record))

    def make_eval_env(self) -> RunEnv:
        """Every view is rendered, so videos and perturbations show the saliency; the agent reads its own."""
        return self._env(ALL_VIEWS)

    def load_demo_file(self) -> None:
        cfg = self.config
        if cfg.demos is not None and self._demo_file is None:
            self._demo_file = self._load(Path(cfg.demos))

    def _load(self, path: Path) -> Demos:
        cfg = self.config
        return load_demos(
            path,
            task=cfg.task,
            image_size=cfg.image_size,
            action_repeat=cfg.action_repeat,
            goal_marker=cfg.goal_marker,
            multisample=cfg.multisample,
        )

    def demos(self, run_dir: Path) -> Demos:
        cfg = self.config
        if cfg.demos is not None:
            self.load_demo_file()
            assert self._demo_file is not None
            demos, self._demo_file = self._demo_file, None
            return demos
        path = run_dir / DEMO_FILE
        if path.exists():
            return self._load(path)
        demos = record_demos(
            cfg.task,
            cfg.demo_episodes,
            views=ALL_VIEWS,
            image_size=cfg.image_size,
            first_seed=DEMO_SEED_BASE,
            saliency=cfg.saliency,
            action_repeat=cfg.action_repeat,
            goal_marker=cfg.goal_marker,
            multisample=cfg.multisample,
        )
        save_demos(demos, path)
        return demos

    def fit_to_demos(self, agent: Any, demos: Demos) -> None:
        return None


class StateWiring:
    """PRIVILEGED: the agent reads Fetch's state vector (observation ++ desired goal), standardised by
    the demos' statistics; the buffer relabels goals in hindsight. Nothing is rendered."""

    name: ClassVar[str] = "state"
    renders: ClassVar[bool] = False
    train_fields: ClassVar[tuple[str, ...]] = ()

    def __init__(self, config: TrainConfig, method: MethodSpec):
        self.config, self.method = config, method

    def make_agent(self, device: torch.device, augment_generator: torch.Generator | None = None) -> SACAgent:
        return make_state_agent(self.config.task, action_dim(), device, self.config.sac)

    def make_buffer(self, device: torch.device, seed: np.random.SeedSequence) -> ReplayBuffer:
        cfg = self.config
        return replay_buffer(cfg, state_shapes(cfg.task), device, seed, obs_dtype=np.float32, hindsight=_hindsight(cfg))

    def _env(self) -> FetchStateEnv:
        from dcct.envs.fetch_state import FetchStateEnv

        return FetchStateEnv(self.config.task, self.config.action_repeat)

    def make_train_env(self) -> RunEnv:
        return _in_thread_if(self.config.overlap_env, self._env)

    def make_eval_env(self) -> RunEnv:
        return self._env()

    def load_demo_file(self) -> None:
        if self.config.demos is not None:  # the config refuses it too; a wiring never trusts that alone
            raise DcctError(f"method {self.config.method} records its own state demos; --demos is for pixel methods")

    def demos(self, run_dir: Path) -> Demos:
        cfg = self.config
        return record_state_demos(
            cfg.task, cfg.demo_episodes, first_seed=DEMO_SEED_BASE, action_repeat=cfg.action_repeat
        )

    def fit_to_demos(self, agent: Any, demos: Demos) -> None:
        if self.config.state_normalize:
            assert isinstance(agent, StateSACAgent)
            states = demos.obs[STATE_VIEW]
            agent.fit_normalisation(torch.from_numpy(states.reshape(-1, states.shape[-1])))


def _hindsight(config: TrainConfig) -> HindsightGoals | None:
    """HER on the state goal, when `her.ratio` asks for it."""
    if config.her.ratio == 0:
        return None
    return HindsightGoals(config.her.ratio, STATE_VIEW, ACHIEVED_VIEW, GOAL_DIM, SUCCESS_THRESHOLD)


class PrivilegedCriticWiring:
    """PRIVILEGED TRAINING: the method's pixel views for the actor, which is all that is deployed, and
    Fetch's state vector for the critic (the `state-sac` oracle), with HER on the state goal. The
    training env returns both; evaluation renders the views alone, as for the method itself."""

    name: ClassVar[str] = "asym"
    renders: ClassVar[bool] = True

    def __init__(self, config: TrainConfig, method: MethodSpec):
        self.config, self.method = config, method
        # The pixel actor's losses (the oracle's fill the usual columns); an option's term adds its
        # column only when it is on, so that the runs without it keep their train.csv header.
        self.train_fields: tuple[str, ...] = (
            "pixel_actor_loss",
            "pixel_entropy",
            "pixel_q",
            "pixel_bc_loss",
            "pixel_bc_accepted",
            *(["pixel_distill_loss"] if config.privileged.distill_weight else []),
            *(["pixel_aux_loss"] if config.privileged.aux_weight else []),
        )
        self._pixels = PixelWiring(config, method)
        self._state = StateWiring(config, method)

    def make_agent(self, device: torch.device, augment_generator: torch.Generator | None = None) -> AsymmetricSACAgent:
        cfg, privileged = self.config, self.config.privileged
        return make_privileged_agent(
            self.method,
            cfg.task,
            cfg.crop_size,
            device,
            cfg.sac,
            cfg.encoder,
            cfg.curl,
            augment_generator,
            shift_pad=cfg.svea.shift_pad,
            actor_rows=privileged.actor_rows,
            distill_weight=privileged.distill_weight,
            aux_weight=privileged.aux_weight,
            actor_demo_rows=privileged.actor_demo_rows,
        )

    def make_buffer(self, device: torch.device, seed: np.random.SeedSequence) -> ReplayBuffer:
        cfg = self.config
        pixels = dict(observation_shapes(self.method.views, cfg.image_size))
        states = state_shapes(cfg.task)
        dtypes = {**{v: np.dtype(np.uint8) for v in pixels}, **{k: np.dtype(np.float32) for k in states}}
        return replay_buffer(
            cfg,
            {**pixels, **states},
            device,
            seed,
            obs_dtype=dtypes,
            hindsight=_hindsight(cfg),
            next_views=tuple(states),  # the critic reads the next state; nothing reads the next frames
        )

    def make_train_env(self) -> RunEnv:
        from dcct.envs.privileged import WithPrivilegedState

        return _in_thread_if(self.config.overlap_env, lambda: WithPrivilegedState(self._pixels._env(self.method.views)))

    def make_eval_env(self) -> RunEnv:
        return self._pixels.make_eval_env()

    def load_demo_file(self) -> None:
        self._pixels.load_demo_file()

    def demos(self, run_dir: Path) -> Demos:
        """The pixel demos, with the state of the same episodes: the state env replays each seed exactly."""
        pixels = self._pixels.demos(run_dir)
        cfg = self.config
        states = record_state_demos(
            cfg.task, pixels.num_episodes, first_seed=DEMO_SEED_BASE, action_repeat=cfg.action_repeat
        )
        if not (np.array_equal(states.seed, pixels.seed) and np.allclose(states.action, pixels.action)):
            raise DcctError(
                f"the pixel demos (seeds {pixels.seed.tolist()}) are not the episodes the state env replays "
                f"(seeds {states.seed.tolist()}); a privileged critic needs demos recorded by dcct itself, "
                "so leave --demos out"
            )
        return dataclasses.replace(pixels, obs={**pixels.obs, **states.obs})

    def fit_to_demos(self, agent: Any, demos: Demos) -> None:
        assert isinstance(agent, AsymmetricSACAgent)
        self._state.fit_to_demos(agent.oracle, demos)
