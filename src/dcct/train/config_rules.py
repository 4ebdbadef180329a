"""Which config fields a method's way of observing (pixels, state, or a pixel actor on a state
critic) can use: `TrainConfig`'s check, kept beside it."""

from __future__ import annotations

from typing import Any

from dcct.errors import DcctError


def _flag(name: str) -> str:
    """A config field's command-line flag (`TrainConfig`'s errors name fields by it)."""
    return "--" + name.replace("_", "-")


def check_fields_of_the_wiring(config: Any) -> None:
    """Refuse the fields of a `TrainConfig` that its method's way of observing cannot use."""
    observes_state = config.spec.observation == "state"
    if config.privileged_critic:
        if observes_state:
            raise DcctError(
                f"{_flag('privileged_critic')} gives a pixel method the oracle as its critic; method "
                f"{config.method} is the oracle, so leave it false"
            )
        for name in ("hindsight_rerender", "bc_pretrain_iterations"):
            if getattr(config, name):
                raise DcctError(f"{_flag(name)} is not built for {_flag('privileged_critic')}; leave it off")
    demo_rows = config.privileged_actor_demo_rows
    if demo_rows is not None and (not isinstance(demo_rows, int) or isinstance(demo_rows, bool) or demo_rows < 0):
        raise DcctError(
            f"{_flag('privileged_actor_demo_rows')} must be a non-negative integer or none (all), got {demo_rows!r}"
        )
    if not config.privileged_critic:
        if config.privileged_actor_rows != "unrelabelled":
            raise DcctError(
                f"{_flag('privileged_actor_rows')} chooses the rows of a privileged critic's pixel actor; "
                f"set {_flag('privileged_critic')} true or leave it unrelabelled"
            )
        if config.privileged_actor_demo_rows is not None:
            raise DcctError(
                f"{_flag('privileged_actor_demo_rows')} caps the demo rows of a privileged critic's pixel actor; "
                f"set {_flag('privileged_critic')} true or leave it none"
            )
        if config.privileged_distill_weight:
            raise DcctError(
                f"{_flag('privileged_distill_weight')} distils a privileged critic's state actor; "
                f"set {_flag('privileged_critic')} true or leave it 0"
            )
        if config.privileged_aux_weight:
            raise DcctError(
                f"{_flag('privileged_aux_weight')} regresses a privileged critic's state from the pixels; "
                f"set {_flag('privileged_critic')} true or leave it 0"
            )
    if config.ibrl.enabled and (observes_state or config.privileged_critic):
        raise DcctError(
            "--ibrl.enabled trains a BC actor from pixels beside a pixel critic; "
            f"{'the oracle' if observes_state else '--privileged-critic'} has none, so leave it false"
        )
    if config.ibrl.enabled and config.demo_episodes == 0 and config.demos is None:
        raise DcctError("--ibrl.enabled clones the demos; set --demo-episodes to 1 or more")
    if not config.privileged_critic and config.her_ratio > 0 and not observes_state:
        raise DcctError(
            f"{_flag('her_ratio')} relabels vector goals; method {config.method} sees its goal only in "
            "pixels, so it needs --her-ratio 0 (state-sac, or --privileged-critic true, may use it)"
        )
    if not observes_state:
        return
    if config.hindsight_rerender:
        raise DcctError(
            f"{_flag('hindsight_rerender')} redraws a goal marker in pixels; method {config.method} relabels its "
            f"vector goals with {_flag('her_ratio')}, so leave it false"
        )
    if config.actor_own_head is not None:
        raise DcctError(
            f"{_flag('actor_own_head')} chooses how an actor reads an image encoder; method {config.method} "
            "has none, so leave it unset"
        )
    if config.goal_marker != "fetch":
        raise DcctError(f"{_flag('goal_marker')} changes what cameras see; method {config.method} sees none")
    if config.multisample != 4:
        raise DcctError(f"{_flag('multisample')} changes how cameras render; method {config.method} renders none")
    if config.demos is not None:
        raise DcctError(f"method {config.method} records its own state demos; {_flag('demos')} is for pixel methods")
