"""The paper's experiments as named grids: which (task, method, overrides) cells each one trains.

A cell is one line of a table or one curve of a figure; `dcct sweep` runs each cell once per seed.
See docs/experiments.md for what each grid reproduces.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from dcct.errors import DcctError
from dcct.registry import TABLE1_TASKS

ALL_TASKS: tuple[str, ...] = TABLE1_TASKS
PRETRAIN_ITERATIONS: tuple[int, ...] = (0, 100, 1000, 2000, 4000)


@dataclass(frozen=True)
class Cell:
    """One grid cell: a task, a method, and the config overrides that make it this cell."""

    task: str
    method: str
    label: str
    """What tells the cell apart within its task: the method, or e.g. "100 iters"."""
    overrides: dict[str, Any] = field(default_factory=dict)
    """Dotted config overrides of this cell only (e.g. {"curl.iterations": 100})."""
    slug: str = ""
    """The label as a file-name part; the method when empty."""

    def run_name(self, seed: int) -> str:
        return f"{self.task}-{self.slug or self.method}-s{seed}"


@dataclass(frozen=True)
class Experiment:
    name: str
    description: str
    """What it reproduces, for `dcct sweep --list` and the report."""
    tasks: tuple[str, ...]
    """The tasks it runs by default."""
    cells_for_task: Callable[[str], list[Cell]]
    """task -> the cells of that task (a function, so task filters stay simple)."""

    def cells(self, tasks: Sequence[str] | None = None) -> list[Cell]:
        chosen = self.tasks if tasks is None else tuple(tasks)
        unknown = [t for t in chosen if t not in self.tasks]
        if unknown:
            raise DcctError(f"experiment {self.name} has no task {unknown[0]!r}; choose from " + ", ".join(self.tasks))
        if not chosen:
            raise DcctError(f"no tasks chosen for experiment {self.name}; pass e.g. --tasks {self.tasks[0]}")
        return [cell for task in chosen for cell in self.cells_for_task(task)]


def _methods(*methods: str) -> Callable[[str], list[Cell]]:
    return lambda task: [Cell(task, m, m) for m in methods]


def _pretrain_cells(task: str) -> list[Cell]:
    return [Cell(task, "dcct", f"{n} iters", {"curl.iterations": n}, slug=f"dcct-pre{n}") for n in PRETRAIN_ITERATIONS]


EXPERIMENTS: dict[str, Experiment] = {
    e.name: e
    for e in [
        Experiment(
            "table1",
            "Table 1: dcct against FERM, SVEA (CNN) and SVEA (ViT) on the three tasks",
            ALL_TASKS,
            _methods("dcct", "ferm", "svea-cnn", "svea-vit"),
        ),
        Experiment(
            "ablation-patching",
            "Fig. 4: patching method, linear patches of 16 and 8 against the conv tokenizer",
            ALL_TASKS,
            _methods("patch16", "patch8", "dcct"),
        ),
        Experiment(
            "ablation-transformer",
            "Fig. 5: Transformer against CNN only (dcct's conv section), on Reach",
            ("reach",),
            _methods("dcct", "cnn-only"),
        ),
        Experiment(
            "ablation-pretrain",
            "Fig. 6: contrastive pretraining iterations, on Pick-and-Place",
            ("pick_and_place",),
            _pretrain_cells,
        ),
        Experiment(
            "ablation-saliency",
            "Fig. 7: with and without the saliency view, on the three tasks",
            ALL_TASKS,
            _methods("dcct", "dcct-2view"),
        ),
    ]
}


def get_experiment(name: str) -> Experiment:
    try:
        return EXPERIMENTS[name]
    except KeyError:
        raise DcctError(f"unknown experiment {name!r}; choose from " + ", ".join(EXPERIMENTS)) from None
