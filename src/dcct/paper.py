"""The paper's numbers, in one place: its Table 1, read by `dcct report`, `dcct bench` and
benchmarks/gpu.sh. Keyed by dcct's method names (`dcct.methods`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

Steps = int | None


@dataclass(frozen=True)
class PaperRow:
    """One method's row of the paper's Table 1."""

    method: str
    """The paper's name for the method."""
    cells: Mapping[str, tuple[Steps, Steps, float]]
    """Task -> (steps to 90%, steps to convergence, final success in %); None is the paper's "–"."""
    ms_per_step: float
    """The paper's average time per step, in ms, on the paper's hardware."""


#: The paper's Table 1 (docs/decisions.md, "The paper's Table 1").
PAPER_TABLE1: dict[str, PaperRow] = {
    "ferm": PaperRow(
        "FERM",
        {"reach": (8_000, 19_000, 100), "pick_and_place": (62_000, 78_000, 100), "push": (None, 203_000, 65)},
        32.2,
    ),
    "svea-cnn": PaperRow(
        "SVEA (CNN)",
        {"reach": (5_000, 10_000, 100), "pick_and_place": (51_000, 72_000, 100), "push": (None, 170_000, 78)},
        102.3,
    ),
    "svea-vit": PaperRow(
        "SVEA (ViT)",
        {"reach": (5_000, 12_000, 100), "pick_and_place": (64_000, 83_000, 100), "push": (None, 186_000, 81)},
        128.6,
    ),
    "dcct": PaperRow(
        "Ours",
        {"reach": (5_000, 12_000, 100), "pick_and_place": (62_000, 66_000, 100), "push": (95_000, 151_000, 94)},
        91.4,
    ),
}

#: The reference of every time ratio, in the paper and in `dcct bench`.
REFERENCE_METHOD = "ferm"


def paper_ms_per_step(method: str) -> float | None:
    """The paper's ms per step for `method`; None for a method the paper does not time."""
    row = PAPER_TABLE1.get(method)
    return None if row is None else row.ms_per_step


def paper_ratio_to_ferm(method: str) -> float | None:
    """The paper's ms per step of `method` over FERM's; None for a method the paper does not time."""
    ms = paper_ms_per_step(method)
    return None if ms is None else ms / PAPER_TABLE1[REFERENCE_METHOD].ms_per_step
