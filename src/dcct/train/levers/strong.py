"""A strong augmentation in the critic's loss, SVEA's scheme (`dcct.agents.strong_augment`): the
svea methods' own, and an option for every other pixel method (section `svea`)."""

from __future__ import annotations

from dcct.agents.strong_augment import SVEAConfig, check_strong_for
from dcct.train.levers.base import Lever, RunFacts


class StrongAugmentationLever(Lever[SVEAConfig]):
    field = "svea"

    def check(self, section: SVEAConfig, run: RunFacts) -> None:
        check_strong_for(section, run.method, saliency=run.saliency, privileged=run.privileged_critic)

    def label(self, section: SVEAConfig, run: RunFacts) -> str:
        """`-aug` for a strong augmentation that is not the method's own (svea-* have random conv)."""
        own = section.strong == "conv" and run.method.rl == "svea"
        return "-aug" if section.strong != "none" and not own else ""
