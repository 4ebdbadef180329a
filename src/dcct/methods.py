"""The methods and ablations, by the names used everywhere (CLI, configs, sweeps, reports).

See docs/decisions.md and ../shared/design.md ("Methods and ablations").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from dcct.errors import DcctError
from dcct.views import ALL_VIEWS, TWO_VIEWS

EncoderKind = Literal["lite_vit", "patch_vit16", "patch_vit8", "cnn_only", "ferm_cnn", "svea_cnn", "svea_vit"]


@dataclass(frozen=True)
class MethodSpec:
    """What a method is made of."""

    name: str
    encoder: EncoderKind
    """Which encoder family the factory builds."""
    views: tuple[str, ...]
    """The views the method observes."""
    pretrain: bool
    """Whether CURL pretraining on the demonstrations runs before RL."""
    rl: Literal["sac", "svea"]
    """`sac`: SAC with random crop. `svea`: SVEA's clean+augmented critic loss."""
    actor_own_head: bool = False
    """How the actor reads the encoder. True, as FERM's, CURL's and SVEA's code: the actor has its own
    Linear -> LayerNorm head over the critic's trunk, detached, recomputed after the critic step.
    False, as DrQ-v2: the actor takes the critic encoder's whole output, detached (docs/decisions.md)."""


METHODS: dict[str, MethodSpec] = {
    m.name: m
    for m in [
        MethodSpec("dcct", "lite_vit", ALL_VIEWS, True, "sac"),
        MethodSpec("dcct-2view", "lite_vit", TWO_VIEWS, True, "sac"),
        MethodSpec("ferm", "ferm_cnn", TWO_VIEWS, True, "sac", actor_own_head=True),
        MethodSpec("svea-cnn", "svea_cnn", TWO_VIEWS, False, "svea", actor_own_head=True),
        MethodSpec("svea-vit", "svea_vit", TWO_VIEWS, False, "svea", actor_own_head=True),
        MethodSpec("patch16", "patch_vit16", ALL_VIEWS, True, "sac"),
        MethodSpec("patch8", "patch_vit8", ALL_VIEWS, True, "sac"),
        MethodSpec("cnn-only", "cnn_only", ALL_VIEWS, True, "sac"),
    ]
}


def get_method(name: str) -> MethodSpec:
    """Look a method up by name, with a clear error for an unknown one."""
    try:
        return METHODS[name]
    except KeyError:
        raise DcctError(f"unknown method {name!r}; choose from " + ", ".join(METHODS)) from None
