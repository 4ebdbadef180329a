"""The `state-sac` oracle's run: `Trainer`'s loop, checkpoints, logs and summary, on the state env.

Only what differs from a pixel run is here: a float32 replay buffer with optional hindsight
relabelling, demos recorded on the state env from the same seeds and expert, and train/eval envs that
render nothing. The agent (`SACAgent` on an identity state encoder) comes from `train.agent.agent_for`,
as every run's does. The schedule, the expert-reset curriculum, evaluation seeds, eval.csv/train.csv
columns, resume and Ctrl-C are `Trainer`'s.
"""

from __future__ import annotations

import numpy as np
import torch

from dcct.agents.state_sac import StateSACAgent
from dcct.data.demos import record_state_demos
from dcct.data.her import HindsightGoals
from dcct.data.replay import ReplayBuffer
from dcct.envs.fetch_state import FetchStateEnv
from dcct.envs.tasks import ACHIEVED_VIEW, GOAL_DIM, STATE_VIEW, SUCCESS_THRESHOLD, state_shapes
from dcct.envs.threaded import ThreadedEnv
from dcct.train.loop import Trainer
from dcct.train.progress import RunProgress
from dcct.train.seeds import DEMO_SEED_BASE


class StateTrainer(Trainer):
    """A privileged-state run (the oracle bounding what the pixel recipe can reach)."""

    renders = False

    def _make_buffer(self) -> ReplayBuffer:
        cfg = self.config
        hindsight = None
        if cfg.her_ratio > 0:
            hindsight = HindsightGoals(cfg.her_ratio, STATE_VIEW, ACHIEVED_VIEW, GOAL_DIM, SUCCESS_THRESHOLD)
        return self._replay(state_shapes(cfg.task), obs_dtype=np.float32, hindsight=hindsight)

    def _demos(self, progress: RunProgress) -> None:
        episodes = self.config.demo_episodes
        if episodes == 0:
            return
        progress.phase("demos", episodes)
        demos = record_state_demos(
            self.config.task, episodes, first_seed=DEMO_SEED_BASE, action_repeat=self.config.action_repeat
        )
        self.buffer.add_demos(demos)
        if self.config.state_normalize:
            assert isinstance(self.agent, StateSACAgent)
            states = demos.obs[STATE_VIEW]
            self.agent.fit_normalisation(torch.from_numpy(states.reshape(-1, states.shape[-1])))
        progress.advance(episodes)

    def make_train_env(self) -> FetchStateEnv | ThreadedEnv:  # type: ignore[override]
        if self.config.overlap_env:
            return ThreadedEnv(lambda: FetchStateEnv(self.config.task, self.config.action_repeat))
        return FetchStateEnv(self.config.task, self.config.action_repeat)

    def make_eval_env(self) -> FetchStateEnv:  # type: ignore[override]
        return FetchStateEnv(self.config.task, self.config.action_repeat)
