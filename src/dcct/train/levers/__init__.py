"""The section registry: every optional lever of a run, in the order results names list them.

A lever is a module of this package: its config section (a field of `LeverSections`, which
`TrainConfig` inherits), its checks, its part of the results name and its hooks in the training
loop (`dcct.train.levers.base.Lever`). Adding one is a module here, a field below and an entry in
`LEVERS` (docs/build.md, "Adding a lever")."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from dcct.agents.ibrl import IBRLConfig
from dcct.agents.strong_augment import SVEAConfig
from dcct.train.levers.base import HookInputs, Lever, LoopHooks, RunFacts
from dcct.train.levers.bc_pretrain import BCPretrainConfig, BCPretraining
from dcct.train.levers.demo_sampling import DemoSampling
from dcct.train.levers.expert_reset import ExpertResetConfig, ExpertResets
from dcct.train.levers.her import HERConfig, HindsightGoalRelabelling
from dcct.train.levers.hindsight import HindsightConfig, HindsightRerendering
from dcct.train.levers.ibrl import ImitationBootstrappedRL
from dcct.train.levers.looks import GoalMarker, Multisampling
from dcct.train.levers.privileged import PrivilegedCritic, PrivilegedCriticConfig
from dcct.train.levers.strong import StrongAugmentationLever

LEVERS: tuple[Lever[Any], ...] = (
    PrivilegedCritic(),
    HindsightGoalRelabelling(),
    StrongAugmentationLever(),
    ImitationBootstrappedRL(),
    DemoSampling(),
    HindsightRerendering(),
    ExpertResets(),
    BCPretraining(),
    GoalMarker(),
    Multisampling(),
)

#: The sections whose flags are spelled flat (`--privileged-critic`).
FLAT_SECTIONS = frozenset(lever.field for lever in LEVERS if lever.flat_flags)


def spelled_flag(dotted: str) -> str:
    """The flag that `--help-config` shows for the field `dotted` (every spelling works: `field_name`)."""
    head = dotted.split(".", 1)[0]
    return "--" + (dotted.replace(".", "-") if head in FLAT_SECTIONS else dotted).replace("_", "-")


@dataclass(frozen=True)
class LeverSections:
    """The levers' sections of `TrainConfig` that are sections (the looks and the demo share are
    plain fields of it)."""

    privileged: PrivilegedCriticConfig = field(default_factory=PrivilegedCriticConfig)
    """PRIVILEGED TRAINING: a pixel actor against the state oracle as critic (`dcct.train.levers.privileged`)."""
    her: HERConfig = field(default_factory=HERConfig)
    """HER on vector goals, for the oracle and a privileged critic (`dcct.train.levers.her`)."""
    hindsight: HindsightConfig = field(default_factory=HindsightConfig)
    """HER for pixels by re-rendering (`dcct.train.levers.hindsight`)."""
    expert_reset: ExpertResetConfig = field(default_factory=ExpertResetConfig)
    """Training episodes started from expert states (`dcct.train.levers.expert_reset`)."""
    bc_pretrain: BCPretrainConfig = field(default_factory=BCPretrainConfig)
    """Behaviour cloning before the online phase (`dcct.train.levers.bc_pretrain`)."""
    ibrl: IBRLConfig = field(default_factory=IBRLConfig)
    """IBRL (`dcct.agents.ibrl`), for the pixel methods: a frozen BC actor proposing actions beside
    the RL actor, the target critic choosing. Off (`ibrl.enabled false`) in both presets."""
    svea: SVEAConfig = field(default_factory=SVEAConfig)
    """SVEA's scheme: svea-cnn and svea-vit, and any pixel method with a strong augmentation
    (`svea.strong`, results named `<method>-aug`; `none` for every other method in both presets)."""


def check_levers(config: Any, run: RunFacts) -> None:
    """Each lever's checks on its section of `config` (a `TrainConfig`)."""
    for lever in LEVERS:
        lever.check(getattr(config, lever.field), run)


def lever_labels(config: Any, run: RunFacts) -> str:
    """The levers' part of the run's results name, in `LEVERS`' order (`-asym-allrows-marker`)."""
    return "".join(lever.label(getattr(config, lever.field), run) for lever in LEVERS)


class AllHooks(LoopHooks):
    """The hooks of every lever that gives some, called in `LEVERS`' order."""

    def __init__(self, hooks: list[LoopHooks]):
        self.hooks = hooks

    def demo_phases(self) -> tuple[Any, ...]:
        return tuple(phase for hook in self.hooks for phase in hook.demo_phases())

    def warmup_action(self, obs: Any) -> Any:
        return next((a for hook in self.hooks if (a := hook.warmup_action(obs)) is not None), None)

    def episode_ended(self, env: Any, buffer: Any) -> None:
        for hook in self.hooks:
            hook.episode_ended(env, buffer)

    def reset_options(self, step: int) -> dict[str, Any] | None:
        options = [o for hook in self.hooks if (o := hook.reset_options(step)) is not None]
        return {k: v for o in options for k, v in o.items()} or None

    def extra_frames(self, episodes: int, per_episode: int) -> int:
        return sum(hook.extra_frames(episodes, per_episode) for hook in self.hooks)


def loop_hooks(config: Any, inputs: HookInputs) -> AllHooks:
    """Every lever's hooks for a run of `config` (a `TrainConfig`)."""
    made = (lever.hooks(getattr(config, lever.field), inputs) for lever in LEVERS)
    return AllHooks([hook for hook in made if hook is not None])
