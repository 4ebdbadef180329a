"""The names users type: tasks, presets and devices, in one place and without heavy imports, so that
`dcct --help` can build its choices from them. The objects behind the names live with their code
(`dcct.envs.tasks.TASKS`, `dcct.train.config.preset`, `dcct.models.config.ENCODER_PRESETS`), and
each of those checks its keys against this module."""

from __future__ import annotations

#: Task names, as the CLI lists them, with their display names in reports.
TASKS: dict[str, str] = {"reach": "Reach", "push": "Push", "pick_and_place": "Pick-and-Place"}
TASK_NAMES: tuple[str, ...] = tuple(TASKS)

#: The tasks in the column order of the paper's Table 1.
TABLE1_TASKS: tuple[str, ...] = ("reach", "pick_and_place", "push")

#: `paper`: faithful to the paper, for a GPU; `cpu`: sized for a 2-core CPU.
PRESETS: tuple[str, ...] = ("paper", "cpu")

DEVICES: tuple[str, ...] = ("auto", "cpu", "cuda")
