"""The methods and ablations, by the names used everywhere (CLI, configs, sweeps, reports).

See docs/decisions.md and docs/experiments.md for the ablations.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from dcct.errors import DcctError
from dcct.views import ALL_VIEWS, TWO_VIEWS

EncoderKind = Literal["lite_vit", "patch_vit16", "patch_vit8", "cnn_only", "ferm_cnn", "svea_cnn", "svea_vit", "state"]
Observation = Literal["pixels", "state"]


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
    actor_own_head: bool = True
    """How the actor reads the encoder. True, as FERM's, CURL's and SVEA's code: the actor has its own
    Linear -> LayerNorm head over the critic's trunk, detached, recomputed after the critic step.
    False, as DrQ-v2: the actor takes the critic encoder's whole output, detached. Every pixel method
    takes its own head, chosen by two seeds of each wiring on Reach (docs/decisions.md). The presets
    write it into `TrainConfig.actor_own_head`, which is what a run builds."""
    observation: Observation = "pixels"
    """`pixels`: rendered views. `state`: Fetch's privileged state vector, nothing rendered (an oracle)."""


METHODS: dict[str, MethodSpec] = {
    m.name: m
    for m in [
        MethodSpec("dcct", "lite_vit", ALL_VIEWS, True, "sac"),
        MethodSpec("dcct-2view", "lite_vit", TWO_VIEWS, True, "sac"),
        MethodSpec("ferm", "ferm_cnn", TWO_VIEWS, True, "sac"),
        MethodSpec("svea-cnn", "svea_cnn", TWO_VIEWS, False, "svea"),
        MethodSpec("svea-vit", "svea_vit", TWO_VIEWS, False, "svea"),
        MethodSpec("patch16", "patch_vit16", ALL_VIEWS, True, "sac"),
        MethodSpec("patch8", "patch_vit8", ALL_VIEWS, True, "sac"),
        MethodSpec("cnn-only", "cnn_only", ALL_VIEWS, True, "sac"),
    ]
}

#: Privileged-state oracles: the same SAC and demos on Fetch's state vector, no pixels. Kept apart
#: from `METHODS`, which every pixel tool (bench, floor, encoder tests) iterates over.
ORACLES: dict[str, MethodSpec] = {
    "state-sac": MethodSpec("state-sac", "state", (), False, "sac", actor_own_head=False, observation="state"),
}
ALL_METHODS: dict[str, MethodSpec] = {**METHODS, **ORACLES}


def get_method(name: str) -> MethodSpec:
    """Look a method (pixel method or oracle) up by name, with a clear error for an unknown one."""
    try:
        return ALL_METHODS[name]
    except KeyError:
        raise DcctError(f"unknown method {name!r}; choose from " + ", ".join(ALL_METHODS)) from None


def get_pixel_method(name: str, tool: str) -> MethodSpec:
    """Like `get_method`, but refuse an oracle: `tool` (e.g. "dcct bench") works on pixels only."""
    return require_pixels(get_method(name), tool)


def require_pixels(spec: MethodSpec, tool: str) -> MethodSpec:
    """`spec`, unless it is an oracle: `tool` (e.g. "dcct eval --perturb") works on pixels only."""
    if spec.observation != "pixels":
        raise DcctError(
            f"{tool} works on pixel methods only; {spec.name} acts on privileged state and renders "
            f"nothing (choose from {', '.join(METHODS)})"
        )
    return spec
