"""PRIVILEGED TRAINING: the method's pixel actor trained against the `state-sac` oracle as its
critic (`dcct.agents.asym_sac`, wired by `dcct.train.wiring.PrivilegedCriticWiring`)."""

from __future__ import annotations

from dataclasses import dataclass

from dcct.agents.asym_sac import ACTOR_ROWS
from dcct.errors import DcctError
from dcct.train.levers.base import Lever, RunFacts, flag


@dataclass(frozen=True)
class PrivilegedCriticConfig:
    """PRIVILEGED TRAINING (results name it `<method>-asym`); off in both presets."""

    critic: bool = False
    """Train the method's pixel encoder and actor against the `state-sac` oracle as critic
    (asymmetric actor-critic, Pinto et al. 2017). The critic reads Fetch's state and relabels its
    goals with `her.ratio`; the actor maximises its Q at the episode's real goal (on the rows
    `actor_rows` picks), with the Q-filtered BC term, and is all that is deployed: evaluation and
    exported policies read pixels only. The `sac` fields set both halves. False: the method itself."""
    actor_rows: str = "unrelabelled"
    """Which rows of each batch train the pixel actor. `unrelabelled`: the rows whose goal was not
    relabelled (the demo rows and 1 - her.ratio of the online ones). `all`: every row, the critic
    asked at the row's own episode goal, the one its pixels show (results named
    `<method>-asym-allrows`). With the cpu recipe's half-demo batches and her.ratio 0.8,
    `unrelabelled` leaves the actor about 6 online rows in 64."""
    actor_demo_rows: int | None = None
    """At most this many of each batch's demo rows train the pixel actor (the first ones; the buffer
    draws them at random), its online rows all kept. With the cpu recipe's half-demo batches of 64,
    the actor's rows are 32 demo rows and about 6 online ones, and their forward and backward
    through the encoder are most of a step: 8 demo rows make the actor's update about half as
    costly (docs/performance.md; results named `<method>-asym-demo<N>`). None: all of them."""
    distill_weight: float = 0.0
    """Weight of a term that pulls the pixel actor's mean action toward the oracle's state actor's
    (the teacher, detached) on the actor's rows, at their own goal, scaled by the batch's mean |Q|
    as the BC term is: weight * mean|Q| * ||pi(o) - pi_state(s, g)||^2. The rows come from the pixel
    actor's own episodes, so this is DAgger's student-teacher scheme on top of the Q term (results
    named `<method>-asym-distill`). 0: off."""
    aux_weight: float = 0.0
    """Weight of an auxiliary term on the pixel encoder: a linear head on its features regresses the
    critic's standardised state vector (observation and goal) at the row's own goal, on the actor's
    rows, weight * mean|Q| * mean squared error. It asks the pixels for the gripper's, the block's
    and the goal's positions directly, where the Q term asks only through the action (results named
    `<method>-asym-aux`). 0: off."""


class PrivilegedCritic(Lever[PrivilegedCriticConfig]):
    field = "privileged"
    flat_flags = True

    def check(self, section: PrivilegedCriticConfig, run: RunFacts) -> None:
        for name in ("aux_weight", "distill_weight"):
            if not getattr(section, name) >= 0:
                raise DcctError(f"{flag('privileged_' + name)} must be >= 0, got {getattr(section, name)!r}")
        if section.actor_rows not in ACTOR_ROWS:
            raise DcctError(
                f"{flag('privileged_actor_rows')} {section.actor_rows!r} is unknown; choose from "
                + ", ".join(ACTOR_ROWS)
            )
        rows = section.actor_demo_rows
        if rows is not None and (not isinstance(rows, int) or isinstance(rows, bool) or rows < 0):
            raise DcctError(
                f"{flag('privileged_actor_demo_rows')} must be a non-negative integer or none (all), got {rows!r}"
            )
        if section.critic:
            if run.observes_state:
                raise DcctError(
                    f"{flag('privileged_critic')} gives a pixel method the oracle as its critic; method "
                    f"{run.method.name} is the oracle, so leave it false"
                )
            return
        off = {
            "actor_rows": ("unrelabelled", "chooses the rows of a privileged critic's pixel actor", "unrelabelled"),
            "actor_demo_rows": (None, "caps the demo rows of a privileged critic's pixel actor", "none"),
            "distill_weight": (0.0, "distils a privileged critic's state actor", "0"),
            "aux_weight": (0.0, "regresses a privileged critic's state from the pixels", "0"),
        }
        for name, (default, what, shown) in off.items():
            if getattr(section, name) != default:
                raise DcctError(
                    f"{flag('privileged_' + name)} {what}; set {flag('privileged_critic')} true or leave it {shown}"
                )

    def label(self, section: PrivilegedCriticConfig, run: RunFacts) -> str:
        if not section.critic:
            return ""
        parts = ["-asym"]
        parts += ["-allrows"] if section.actor_rows == "all" else []
        parts += ["-distill"] if section.distill_weight else []
        parts += ["-aux"] if section.aux_weight else []
        parts += [f"-demo{section.actor_demo_rows}"] if section.actor_demo_rows is not None else []
        return "".join(parts)
