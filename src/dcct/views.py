"""The camera views an observation can hold, and their channel counts.

An observation is a dict from view name to a uint8 CHW image (HWC never leaves the env).
Batched, it is a dict from view name to a uint8 tensor of shape (B, C, H, W).
"""

from __future__ import annotations

from collections.abc import Sequence

from dcct.errors import DcctError

#: Every view dcct knows, with its channel count, in canonical order.
VIEW_CHANNELS: dict[str, int] = {
    "eye_in_hand": 3,  # RGB camera mounted on the gripper
    "eye_to_hand": 3,  # fixed third-person RGB camera
    "saliency": 1,  # spectral-residual saliency of the eye-to-hand frame
}

ALL_VIEWS: tuple[str, ...] = tuple(VIEW_CHANNELS)
TWO_VIEWS: tuple[str, ...] = ("eye_in_hand", "eye_to_hand")


def check_views(views: Sequence[str]) -> tuple[str, ...]:
    """Validate a list of view names and return it as a tuple in canonical order."""
    views = tuple(views)
    if not views:
        raise DcctError("no views requested; choose one or more of " + ", ".join(ALL_VIEWS))
    unknown = [v for v in views if v not in VIEW_CHANNELS]
    if unknown:
        raise DcctError(f"unknown view {unknown[0]!r}; choose from " + ", ".join(ALL_VIEWS))
    if len(set(views)) != len(views):
        raise DcctError(f"view listed twice in {list(views)}; list each view once")
    if "saliency" in views and "eye_to_hand" not in views:
        # The saliency view is cropped with the eye-to-hand window, so it needs its source.
        raise DcctError("the saliency view needs the eye_to_hand view; add eye_to_hand to the views")
    return tuple(v for v in ALL_VIEWS if v in views)
