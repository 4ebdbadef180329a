"""The renderer's anti-aliasing: how many samples per pixel MuJoCo's offscreen framebuffer takes.

Fetch's models keep MuJoCo's default of 4 (`model.vis.quality.offsamples`). Turning it off (0)
renders Push's two 64 px views in about 40% of the time on Mesa's software renderer, and changes
the pixels at edges (docs/performance.md measures both), so it is a named option that results carry in their
name, off in both presets. No MuJoCo import here: configs and demo files check the value too.
"""

from __future__ import annotations

from dcct.errors import DcctError

#: MuJoCo's default offscreen multisampling, which the Fetch models keep.
FETCH_MULTISAMPLE = 4


def check_multisample(samples: object, name: str = "multisample") -> int:
    """`samples` if it is a sample count MuJoCo's offscreen framebuffer takes (0: off)."""
    if not isinstance(samples, int) or isinstance(samples, bool) or not 0 <= samples <= 16:
        raise DcctError(f"{name} {samples!r} is out of range; use 0 (off) to 16 samples per pixel (Fetch's is 4)")
    return samples
