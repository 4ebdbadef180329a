"""`TrainConfig`'s own checks, beside it: the counts, the image sizes, and the fields that the
state oracle, which renders nothing, cannot use. Each lever checks its own section
(`dcct.train.levers`)."""

from __future__ import annotations

from typing import Any

from dcct.envs.tasks import check_action_repeat
from dcct.errors import DcctError
from dcct.train.levers.base import flag as _flag

#: Counts that may be 0, and counts that must be at least 1.
NON_NEGATIVE = ("steps", "init_random_steps", "eval_every", "video_every", "demo_episodes")
POSITIVE = (
    "update_every",
    "updates_per_step",
    "eval_episodes",
    "log_every",
    "checkpoint_every",
    "replay_capacity",
    "nstep",
    "threads",
    "action_repeat",
)
#: Counts in env steps, which must be whole numbers of decisions.
IN_ENV_STEPS = ("steps", "init_random_steps", "eval_every", "video_every", "log_every", "checkpoint_every")


def check_counts(config: Any) -> None:
    """Refuse a count of a `TrainConfig` that is no integer, is out of range, or splits a decision."""
    for name in NON_NEGATIVE + POSITIVE:
        value = getattr(config, name)
        low = 1 if name in POSITIVE else 0
        if not isinstance(value, int) or isinstance(value, bool) or value < low:
            kind = "a positive" if low else "a non-negative"
            raise DcctError(f"{_flag(name)} must be {kind} integer, got {value!r}")
    check_action_repeat(config.action_repeat, name=_flag("action_repeat"))
    for name in IN_ENV_STEPS:
        if getattr(config, name) % config.action_repeat:
            raise DcctError(
                f"{_flag(name)} {getattr(config, name)} is not a multiple of {_flag('action_repeat')} "
                f"{config.action_repeat}; step counts are env steps, so round it to a multiple"
            )


def check_image_sizes(image_size: int, crop_size: int) -> None:
    if not 32 <= image_size <= 480:
        raise DcctError(f"{_flag('image_size')} {image_size} is out of range; use 32 to 480")
    if not 1 <= crop_size <= image_size:
        raise DcctError(
            f"{_flag('crop_size')} {crop_size} is larger than {_flag('image_size')} {image_size}; "
            "the crop must fit in the rendered image"
        )


def check_state_method_fields(config: Any) -> None:
    """Refuse the pixel fields of a `TrainConfig` whose method reads state (the oracle)."""
    if config.spec.observation != "state":
        return
    if config.actor_own_head is not None:
        raise DcctError(
            f"{_flag('actor_own_head')} chooses how an actor reads an image encoder; method {config.method} "
            "has none, so leave it unset"
        )
    if config.demos is not None:
        raise DcctError(f"method {config.method} records its own state demos; {_flag('demos')} is for pixel methods")
