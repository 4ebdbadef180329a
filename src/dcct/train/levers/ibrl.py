"""IBRL (`dcct.agents.ibrl`): a BC actor trained on the demos and frozen, proposing actions beside
the RL actor, the target critic choosing; its noisy rollouts are the warm-up steps."""

from __future__ import annotations

import numpy as np

from dcct.agents.ibrl import IBRLConfig, ImitationProposer
from dcct.agents.sac import SACAgent
from dcct.data.batch import Batch
from dcct.errors import DcctError
from dcct.train.levers.base import DemoPhase, HookInputs, Lever, LoopHooks, RunFacts, demo_steps


class _ImitationFirst(LoopHooks):
    def __init__(self, section: IBRLConfig, agent: SACAgent, ibrl: ImitationProposer, inputs: HookInputs):
        self.section, self.agent, self.ibrl, self.inputs = section, agent, ibrl, inputs
        self.rng = inputs.streams.explore

    def _bc_step(self, batch: Batch) -> float:
        agent = self.agent
        return self.ibrl.train_step(agent.augment({v: batch.obs[v] for v in agent.views}), batch.action)

    def demo_phases(self) -> tuple[DemoPhase, ...]:
        steps = demo_steps(self._bc_step, self.inputs.buffer, self.inputs.batch_size)
        return (DemoPhase("IBRL BC", "ibrl_bc.csv", self.section.bc_iterations, steps, finish=self.ibrl.freeze),)

    def warmup_action(self, obs: dict[str, np.ndarray]) -> np.ndarray | None:
        """IBRL's warm-up: the BC actor's action with Gaussian noise."""
        noise = self.rng.normal(0.0, self.section.warmup_noise, self.agent.action_dim)
        action: np.ndarray = np.clip(self.agent.imitation_action(obs) + noise, -1.0, 1.0).astype(np.float32)
        return action


class ImitationBootstrappedRL(Lever[IBRLConfig]):
    field = "ibrl"

    def check(self, section: IBRLConfig, run: RunFacts) -> None:
        if section.enabled and (run.observes_state or run.privileged_critic):
            raise DcctError(
                "--ibrl.enabled trains a BC actor from pixels beside a pixel critic; "
                f"{'the oracle' if run.observes_state else '--privileged-critic'} has none, so leave it false"
            )
        if section.enabled and not run.has_demos:
            raise DcctError("--ibrl.enabled clones the demos; set --demo-episodes to 1 or more")

    def label(self, section: IBRLConfig, run: RunFacts) -> str:
        return "-ibrl" if section.enabled else ""

    def hooks(self, section: IBRLConfig, inputs: HookInputs) -> LoopHooks | None:
        if not section.enabled:
            return None
        agent = inputs.agent
        assert isinstance(agent, SACAgent) and agent.ibrl is not None, "the check gives IBRL to pixel agents"
        return _ImitationFirst(section, agent, agent.ibrl, inputs)
