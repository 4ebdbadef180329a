"""How much of each batch comes from the demos (`dcct.data.replay.ReplayBuffer`'s `demo_fraction`):
the cpu preset oversamples them, and a run that samples them as uniformly as online steps says so."""

from __future__ import annotations

from dcct.errors import DcctError
from dcct.train.levers.base import Lever, RunFacts, flag


class DemoSampling(Lever[float | None]):
    field = "demo_fraction"

    def check(self, section: float | None, run: RunFacts) -> None:
        if section is not None and not 0 <= section <= 1:
            raise DcctError(f"{flag('demo_fraction')} must be in [0, 1] or none, got {section}")

    def label(self, section: float | None, run: RunFacts) -> str:
        return "-uniform" if section is None and run.default_demo_fraction is not None else ""
