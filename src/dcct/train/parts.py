"""What a run is made of, as `dcct.train.build.build_run` makes it."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from dcct.agents.protocol import Agent
from dcct.data.replay import ReplayBuffer
from dcct.methods import MethodSpec
from dcct.train.config import TrainConfig
from dcct.train.levers.base import LoopHooks
from dcct.train.streams import RunStreams
from dcct.train.wiring import ObservationWiring, RunEnv


@dataclass
class RunParts:
    """Everything a training run is made of, built once from its config."""

    config: TrainConfig
    method: MethodSpec
    wiring: ObservationWiring
    device: torch.device
    streams: RunStreams
    agent: Agent
    buffer: ReplayBuffer
    hooks: LoopHooks
    """What the run's levers do in the training loop (`dcct.train.levers`)."""

    def make_train_env(self) -> RunEnv:
        return self.wiring.make_train_env()

    def make_eval_env(self) -> RunEnv:
        return self.wiring.make_eval_env()
