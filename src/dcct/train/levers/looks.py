"""What the cameras see and how they render: the goal marker (`dcct.envs.goal_marker`) and the
renderer's anti-aliasing (`dcct.envs.multisample`). Both change the environment's look, so results
name them; the state oracle renders nothing and leaves them as Fetch has them."""

from __future__ import annotations

from dcct.envs.goal_marker import check_goal_marker
from dcct.envs.multisample import FETCH_MULTISAMPLE, check_multisample
from dcct.errors import DcctError
from dcct.train.levers.base import Lever, RunFacts, flag


class GoalMarker(Lever[str]):
    field = "goal_marker"

    def check(self, section: str, run: RunFacts) -> None:
        check_goal_marker(section)
        if run.observes_state and section != "fetch":
            raise DcctError(f"{flag('goal_marker')} changes what cameras see; method {run.method.name} sees none")

    def label(self, section: str, run: RunFacts) -> str:
        return "-marker" if section != "fetch" else ""


class Multisampling(Lever[int]):
    field = "multisample"

    def check(self, section: int, run: RunFacts) -> None:
        check_multisample(section, flag("multisample"))
        if run.observes_state and section != FETCH_MULTISAMPLE:
            raise DcctError(f"{flag('multisample')} changes how cameras render; method {run.method.name} renders none")

    def label(self, section: int, run: RunFacts) -> str:
        return f"-ms{section}" if section != FETCH_MULTISAMPLE else ""
