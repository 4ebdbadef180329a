"""What a lever is: a config section with its checks, its part of a results name, and the hooks
it gives the training loop (`dcct.train.levers` lists them)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar, Generic, TypeVar

import numpy as np

from dcct.agents.protocol import Agent
from dcct.data.batch import Batch
from dcct.data.replay import ReplayBuffer
from dcct.methods import MethodSpec
from dcct.train.streams import RunStreams

Section = TypeVar("Section")


def flag(dotted: str) -> str:
    """A config field's command-line flag (errors name fields by it): `sac.batch_size` -> `--sac.batch-size`."""
    return "--" + dotted.replace("_", "-")


@dataclass(frozen=True)
class RunFacts:
    """What a lever's checks and label may ask of the rest of a run's config."""

    method: MethodSpec
    privileged_critic: bool
    """The pixel actor trains against the state oracle as critic (`privileged.critic`)."""
    has_demos: bool
    """Demos go into the buffer: `demo_episodes` of them are recorded, or a `--demos` file is loaded."""
    saliency: str
    default_demo_fraction: float | None
    """The preset's `demo_fraction` for this task and method, which results do not name."""

    @property
    def observes_state(self) -> bool:
        return self.method.observation == "state"


@dataclass(frozen=True)
class DemoPhase:
    """Steps on the demos alone before the first env step: CURL's pretraining, then the levers'
    (BC pretraining, IBRL's BC actor). `dcct.train.demo_phases.run_demo_phase` runs one."""

    name: str
    """Its name in the progress lines ("BC pretraining")."""
    csv_name: str
    """The file in the run directory that its losses go to."""
    iterations: int
    steps: Callable[[int], list[float]]
    """Takes that many steps on demo batches; returns their losses."""
    column: str = "bc_loss"
    """The losses' column in the csv (and their name when one is not finite)."""
    unit: str = "actor steps"
    loss_name: str = "BC loss"
    finish: Callable[[], None] = lambda: None
    """What happens after the last step (IBRL freezes its BC actor)."""


def demo_steps(step: Callable[[Batch], float], buffer: ReplayBuffer, batch_size: int) -> Callable[[int], list[float]]:
    """`DemoPhase.steps` of one `step` per demo batch of `batch_size`."""
    return lambda n: [step(buffer.sample(batch_size, demos_only=True)) for _ in range(n)]


class LoopHooks:
    """What a lever does inside the training loop; every hook does nothing unless a lever says so."""

    def demo_phases(self) -> tuple[DemoPhase, ...]:
        return ()

    def warmup_action(self, obs: dict[str, np.ndarray]) -> np.ndarray | None:
        """The action of a step in `init_random_steps`; None: a uniform random one."""
        return None

    def episode_ended(self, env: Any, buffer: ReplayBuffer) -> None:
        """Called after each training episode's last transition is stored, before the reset."""

    def reset_options(self, step: int) -> dict[str, Any] | None:
        """Options for the reset of the training episode that starts at env step `step`."""
        return None

    def extra_frames(self, episodes: int, per_episode: int) -> int:
        """Replay frames this lever stores beyond the run's own, over `episodes` of `per_episode` decisions."""
        return 0


@dataclass(frozen=True)
class HookInputs:
    """What a lever's hooks are built from (`dcct.train.build.build_run`)."""

    agent: Agent
    buffer: ReplayBuffer
    streams: RunStreams
    steps: int
    """The run's online env steps (`TrainConfig.steps`)."""
    batch_size: int
    """The run's batch size (`sac.batch_size`), which its demo phases sample."""


class Lever(Generic[Section]):
    """One optional part of a run, configured by its section of `TrainConfig` (the field `field`).
    Each method's default does nothing, so a lever defines only what it has."""

    field: ClassVar[str]
    flat_flags: ClassVar[bool] = False
    """Whether its section's flags join the section's name with a dash (`--her-ratio`), as the
    levers that began as fields of their own do, rather than a dot (`--ibrl.enabled`)."""

    def check(self, section: Section, run: RunFacts) -> None:
        """Refuse, with a one-line `DcctError`, what the section asks that the run cannot do."""

    def label(self, section: Section, run: RunFacts) -> str:
        """Its part of the run's results name (`-asym` in `dcct-asym`): '' when it is off."""
        return ""

    def hooks(self, section: Section, inputs: HookInputs) -> LoopHooks | None:
        """What it does in the training loop; None: nothing."""
        return None
