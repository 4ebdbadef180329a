"""The composition root: a resolved config becomes a run's parts here, once.

`build_run` is the only code that turns the method's name into objects: it picks the observation
wiring (`dcct.train.wiring`), seeds the run, and builds the agent (with its random streams), the
replay buffer and the envs' makers. The training loop, `dcct bench` and `dcct floor` receive these
parts; evaluation, export and `load_policy` build their agent and env through `build_policy`, the
same wiring without the training state.

    config ──resolve_config──▶ TrainConfig ──build_run──▶ RunParts ──▶ Trainer.run()
                                    │                       ├ method   (MethodSpec)
                                    └─ wiring_for ─────────▶├ wiring   (pixels | state | asym)
                                                            ├ streams  (exploration, replay, augmentation, ...)
                                                            ├ agent    (SACAgent and kin, AsymmetricSACAgent)
                                                            ├ buffer   (ReplayBuffer, demos kept apart)
                                                            └ envs     (make_train_env, make_eval_env)
"""

from __future__ import annotations

from pathlib import Path

import torch

from dcct.agents.protocol import Agent
from dcct.train.config import TrainConfig
from dcct.train.levers import loop_hooks
from dcct.train.levers.base import HookInputs
from dcct.train.loop import Trainer
from dcct.train.parts import RunParts
from dcct.train.run_dir import resolve_device
from dcct.train.run_store import RunStore
from dcct.train.seeds import seed_everything
from dcct.train.streams import RunStreams
from dcct.train.wiring import ObservationWiring, PixelWiring, PrivilegedCriticWiring, StateWiring

#: The wiring of each kind of observation a method declares (`MethodSpec.observation`), and of the
#: privileged-critic variant of a pixel method.
WIRINGS: dict[str, type[PixelWiring] | type[StateWiring] | type[PrivilegedCriticWiring]] = {
    "pixels": PixelWiring,
    "state": StateWiring,
    "asym": PrivilegedCriticWiring,
}


def wiring_for(config: TrainConfig) -> ObservationWiring:
    """How `config`'s method observes: the one place that reads the observation kind."""
    spec = config.spec
    return WIRINGS["asym" if config.privileged.critic else spec.observation](config, spec)


def build_run(config: TrainConfig) -> RunParts:
    """The parts of a training run of `config`: its threads set and its seeds drawn first, so that
    the networks' initial weights depend on the seed alone. A `--demos` file is read and checked
    here, before anything is written."""
    device = resolve_device(config.device)
    torch.set_num_threads(config.threads)  # before any compute
    seed_everything(config.seed)  # before the networks are initialised
    streams = RunStreams.from_seed(config.seed, device)
    wiring = wiring_for(config)
    wiring.load_demo_file()
    agent = wiring.make_agent(device, streams.augment)
    buffer = wiring.make_buffer(device, streams.replay)
    hooks = loop_hooks(config, HookInputs(agent, buffer, streams, config.steps, config.sac.batch_size))
    return RunParts(config, config.spec, wiring, device, streams, agent, buffer, hooks)


def build_policy(config: TrainConfig, device: torch.device | str = "cpu") -> tuple[Agent, ObservationWiring]:
    """A fresh agent for `config`, to load saved weights into, and the wiring that makes its envs.
    Unlike `build_run` it sets no seed and no thread count: loading a policy changes no global state."""
    wiring = wiring_for(config)
    return wiring.make_agent(torch.device(device)), wiring


def make_trainer(config: TrainConfig, run_dir: Path, quiet: bool = False, store: RunStore | None = None) -> Trainer:
    """A trainer for `config` (built, not run), writing into `run_dir` (and copying it to `store`)."""
    return Trainer(build_run(config), run_dir, quiet=quiet, store=store)
