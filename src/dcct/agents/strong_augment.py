"""Strong augmentation in SVEA's scheme, for any pixel method (Hansen et al. 2021).

The critic learns from the weakly augmented views and from strongly augmented copies of them,
both against the target of the weak next view; the actor and the target never see a strong view.
The kinds: `conv` (SVEA's random convolution), `overlay` (SVEA's blend with a photograph), or
several, each sample drawing one of them.

The strong augmentation changes the full rendered frames, and the weak window (crop or shift) is
then cut from them at the same place as from the clean frames. So the saliency view, which the
env made from the clean eye-to-hand frame, can be made again from the augmented one at the size
the env makes it (`dcct.data.saliency_torch`): a map made from a crop differs from the crop of a
map (correlation about 0.85 on Fetch frames; docs/decisions.md, "Strong augmentation").
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import torch
from torch import Tensor

from dcct.data.augment import random_conv, random_overlay
from dcct.data.overlay_images import photograph_bank
from dcct.data.pixels import to_unit_float
from dcct.data.saliency_torch import spectral_residual
from dcct.errors import DcctError
from dcct.methods import MethodSpec

Obs = Mapping[str, Tensor]

STRONG_KINDS = ("conv", "overlay")
"""The strong augmentations, in canonical order."""


def parse_strong(text: str) -> tuple[str, ...]:
    """`none` -> (); `conv`, `overlay` or a comma-separated mix -> the kinds in canonical order."""
    parts = [p.strip() for p in str(text).split(",") if p.strip()]
    if parts == ["none"]:
        return ()
    unknown = [p for p in parts if p not in STRONG_KINDS]
    if not parts or unknown:
        bad = unknown[0] if unknown else text
        raise DcctError(
            f"unknown strong augmentation {bad!r}; choose none, {', '.join(STRONG_KINDS)} or a mix like conv,overlay"
        )
    if len(set(parts)) != len(parts):
        raise DcctError(f"strong augmentation {text!r} lists a kind twice; list each once")
    return tuple(k for k in STRONG_KINDS if k in parts)


class StrongAugmentation:
    """Strongly augmented copies of a batch of full rendered frames (view -> (B, C, H, W)), float in
    [0, 1]. With several kinds, each sample takes one of them, uniformly. `recompute_saliency`: make
    the saliency view again from the augmented eye-to-hand frame (otherwise it passes through)."""

    def __init__(
        self,
        kinds: tuple[str, ...],
        frame_size: int,
        device: torch.device | str = "cpu",
        overlay_alpha: float = 0.5,
        recompute_saliency: bool = False,
        generator: torch.Generator | None = None,
    ):
        if not kinds:
            raise DcctError("a strong augmentation needs at least one kind; choose from " + ", ".join(STRONG_KINDS))
        self.kinds = kinds
        self.overlay_alpha = overlay_alpha
        self.recompute_saliency = recompute_saliency
        self.generator = generator
        self.photographs = photograph_bank(frame_size, device) if "overlay" in kinds else None

    def _one(self, kind: str, obs: Obs) -> dict[str, Tensor]:
        if kind == "conv":
            return random_conv(obs, self.generator)
        assert self.photographs is not None
        return random_overlay(obs, self.photographs, self.overlay_alpha, self.generator)

    def __call__(self, obs: Obs) -> dict[str, Tensor]:
        outs = [self._one(kind, obs) for kind in self.kinds]
        out = outs[0]
        if len(outs) > 1:
            first = next(iter(obs.values()))
            choice = torch.randint(0, len(outs), (first.shape[0],), device=first.device, generator=self.generator)
            out = {
                view: torch.stack([o[view] for o in outs])[choice, torch.arange(first.shape[0], device=first.device)]
                for view in obs
            }
        if self.recompute_saliency and "saliency" in obs:
            out["saliency"] = spectral_residual(out["eye_to_hand"])
        return {view: to_unit_float(x) for view, x in out.items()}


@dataclass(frozen=True)
class SVEAConfig:
    """SVEA's scheme: its loss weights, its weak augmentation, and its strong augmentation (SVEA's
    defaults). svea-cnn and svea-vit are this scheme; any other pixel method uses it when `strong`
    is not `none` (its results are then named `<method>-aug`)."""

    clean_weight: float = 0.5
    """Weight of the critic loss on the weakly augmented observations (SVEA's alpha)."""
    aug_weight: float = 0.5
    """Weight of the critic loss on the strongly augmented observations (SVEA's beta)."""
    shift_pad: int = 4
    """SVEA's weak augmentation: padding of the random shift, i.e. the largest shift in pixels."""
    strong: str | None = None
    """The strong augmentation of the critic's loss: `conv` (random convolution, SVEA's own),
    `overlay` (a blend with a photograph, `dcct.data.overlay_images`), a mix `conv,overlay` (each
    sample draws one), or `none`. None: the method's own, `conv` for svea-* and `none` for every
    other method; both presets write it out. A method's weak augmentation stays its own (crop or
    shift), and the strong copy is cut at the same place."""
    overlay_alpha: float = 0.5
    """The photograph's weight in `overlay` (SVEA: 0.5)."""

    def __post_init__(self) -> None:
        if self.clean_weight < 0 or self.aug_weight < 0 or self.clean_weight + self.aug_weight == 0:
            raise DcctError(
                f"SVEA clean_weight {self.clean_weight} and aug_weight {self.aug_weight} must be >= 0 and not both 0"
            )
        if not isinstance(self.shift_pad, int) or self.shift_pad < 0:
            raise DcctError(f"SVEA shift_pad must be a non-negative integer, got {self.shift_pad!r}")
        if self.strong is not None:
            parse_strong(self.strong)
        if not 0 < self.overlay_alpha <= 1:
            raise DcctError(f"--svea.overlay-alpha must be in (0, 1], got {self.overlay_alpha}")

    def strong_kinds(self, svea_method: bool) -> tuple[str, ...]:
        """The strong augmentations a method trains with: `strong`, or the method's own when None."""
        if self.strong is None:
            return ("conv",) if svea_method else ()
        return parse_strong(self.strong)


def check_strong_for(svea: SVEAConfig, spec: MethodSpec, *, saliency: str, privileged: bool) -> None:
    """Refuse a strong augmentation that the run cannot use (`TrainConfig`'s check)."""
    kinds = svea.strong_kinds(spec.rl == "svea")
    if spec.rl == "svea" and not kinds:
        raise DcctError(f"{spec.name} is SVEA because of its strong augmentation; set --svea.strong conv or overlay")
    if not kinds:
        return
    if spec.observation == "state":
        raise DcctError(f"--svea.strong augments images; method {spec.name} reads state, so leave it none")
    if privileged:
        raise DcctError(
            "--svea.strong trains a pixel critic on strong views; with --privileged-critic the critic reads state, "
            "so leave it none"
        )
    if "saliency" in spec.views and saliency not in ("spectral_residual", "none"):
        raise DcctError(
            f"--svea.strong makes the saliency view again with spectral residual; --saliency {saliency} has no "
            "such port, so use --saliency spectral_residual"
        )
