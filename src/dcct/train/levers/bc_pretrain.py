"""MoDem's BC seeding: the actor clones the demos alone before the first env step
(`SACAgent.bc_pretrain_step`)."""

from __future__ import annotations

from dataclasses import dataclass

from dcct.agents.sac import SACAgent
from dcct.errors import DcctError
from dcct.train.levers.base import DemoPhase, HookInputs, Lever, LoopHooks, RunFacts, demo_steps, flag


@dataclass(frozen=True)
class BCPretrainConfig:
    """Behaviour cloning before the online phase; off in both presets."""

    iterations: int = 0
    """Actor steps of behaviour cloning on the demos alone, after CURL pretraining and before the
    first env step (MoDem's BC seeding), so that the first episodes come from a policy that imitates
    the expert. The encoder is not trained by it (features detached). Pair it with a small
    `init_random_steps`, or the random steps overwrite what it gave. 0: off (the paper)."""


class _CloneDemos(LoopHooks):
    def __init__(self, phase: DemoPhase):
        self.phase = phase

    def demo_phases(self) -> tuple[DemoPhase, ...]:
        return (self.phase,)


class BCPretraining(Lever[BCPretrainConfig]):
    field = "bc_pretrain"
    flat_flags = True

    def check(self, section: BCPretrainConfig, run: RunFacts) -> None:
        value = section.iterations
        if not isinstance(value, int) or isinstance(value, bool) or value < 0:
            raise DcctError(f"{flag('bc_pretrain_iterations')} must be a non-negative integer, got {value!r}")
        if value and run.privileged_critic:
            raise DcctError(
                f"{flag('bc_pretrain_iterations')} is not built for {flag('privileged_critic')}; leave it off"
            )
        if value and not run.has_demos:
            raise DcctError(f"{flag('bc_pretrain_iterations')} clones the demos; set --demo-episodes to 1 or more")

    def hooks(self, section: BCPretrainConfig, inputs: HookInputs) -> LoopHooks | None:
        if not section.iterations:
            return None
        assert isinstance(inputs.agent, SACAgent), "the check refuses BC pretraining with a privileged critic"
        steps = demo_steps(inputs.agent.bc_pretrain_step, inputs.buffer, inputs.batch_size)
        phase = DemoPhase("BC pretraining", "bc_pretrain.csv", section.iterations, steps)
        return _CloneDemos(phase)
