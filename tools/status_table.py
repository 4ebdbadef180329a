"""The README's status table, generated from the committed results, so that it cannot go stale.

    python tools/status_table.py           # print the table
    python tools/status_table.py --write   # put it into README.md between its markers
    python tools/status_table.py --check   # exit 1 if README.md's table differs from the results

Reads docs/results/cpu_<task>/<method>_s<seed>.json (what benchmarks/learn_cpu.py measured from each
run's eval.csv), docs/results/do_nothing.json (benchmarks/do_nothing.py) and the paper's Table 1
(`dcct.paper`).
"""

from __future__ import annotations

import argparse
import json
import sys
import textwrap
from pathlib import Path

from dcct.paper import PAPER_TABLE1
from dcct.registry import TASKS

ROOT = Path(__file__).resolve().parent.parent
RESULTS = Path("docs/results")
BEGIN, END = "<!-- status: begin (tools/status_table.py) -->", "<!-- status: end -->"
ORDER = ("reach", "push", "pick_and_place")
METHODS = ("dcct", "ferm", "dcct-asym", "state-sac")
#: Where each task's current runs are: Reach's dcct runs at the current actor wiring have their folder.
SOURCES = {("reach", "dcct"): RESULTS / "cpu_reach" / "actor_own_head"}
#: The results' file name where a column shows a labelled variant: the oracle column is the tuned
#: oracle (the upper bound) on the tasks it was tuned for, at the 256-wide MLPs of dcct-asym's critic;
#: Reach's recipe oracle already solves Reach.
NAMES = {("push", "state-sac"): "state-sac-tuned-h256", ("pick_and_place", "state-sac"): "state-sac-tuned-h256"}
HEADER = (
    "| task (results page) | [dcct](docs/learning_core.md) | [ferm](docs/learning_core.md) "
    "| [dcct-asym, PRIVILEGED TRAINING](docs/privileged_critic.md) "
    "| [state-sac, PRIVILEGED](docs/state_sac.md) | doing nothing | [paper](docs/references.md): dcct | paper: FERM |"
)


def records(task: str, method: str, root: Path = ROOT) -> list[dict]:
    folder = root / SOURCES.get((task, method), RESULTS / f"cpu_{task}")
    name = NAMES.get((task, method), method)
    return [json.loads(p.read_text()) for p in sorted(folder.glob(f"{name}_s[0-9]*.json"))]


def cell(runs: list[dict]) -> str:
    if not runs:
        return "not run"
    mean = sum(r["final_success"] for r in runs) / len(runs)
    unfinished = sum(not r["finished"] for r in runs)
    seeds = ", ".join(f"s{r['seed']} {r['final_success']:.2f}" for r in runs)
    return f"**{mean:.2f}** ({seeds}" + (f"; {unfinished} unfinished)" if unfinished else ")")


def render(root: Path = ROOT) -> str:
    floor = json.loads((root / RESULTS / "do_nothing.json").read_text())["tasks"]
    lines = [HEADER, "|" + "---|" * (HEADER.count("|") - 1)]  # a separator cell per column
    steps = []
    for task in ORDER:
        cells = [cell(records(task, m, root)) for m in METHODS]
        paper = [f"{PAPER_TABLE1[m].cells[task][2] / 100:.2f}" for m in ("dcct", "ferm")]
        page = f"docs/results/cpu_{task}/results.md"
        lines.append(
            f"| [{TASKS[task]}]({page}) | " + " | ".join(cells) + f" | {floor[task]['success_last']:.2f} | "
            f"{' | '.join(paper)} |"
        )
        run_steps = {r["steps_run"] for m in METHODS for r in records(task, m, root)}
        steps.append(f"{TASKS[task]} {'/'.join(f'{s // 1000}K' for s in sorted(run_steps))}")
    caption = (
        "Final success: the mean of the last three evaluations, 20 test episodes each, at the `cpu` preset "
        f"({', '.join(steps)} env steps); in bold the mean over the seeds listed. Doing nothing: zero "
        "actions on the same episodes. state-sac on Push and Pick-and-Place is the tuned oracle (γ 0.95, a fixed "
        "entropy coefficient of 0.05, 256-wide MLPs, 100K steps). The paper's columns are its Table 1, at its own "
        "budgets and image size."
    )
    lines += ["", textwrap.fill(caption, width=100)]
    return "\n".join(lines)


def replace_block(text: str, block: str) -> str:
    if BEGIN not in text or END not in text:
        raise SystemExit(f"error: README.md lacks the markers {BEGIN} ... {END}")
    head, rest = text.split(BEGIN, 1)
    return f"{head}{BEGIN}\n{block}\n{END}{rest.split(END, 1)[1]}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--write", action="store_true", help="write the table into README.md")
    mode.add_argument("--check", action="store_true", help="exit 1 if README.md's table is stale")
    args = parser.parse_args()
    block = render()
    readme = ROOT / "README.md"
    if args.write:
        readme.write_text(replace_block(readme.read_text(), block))
        print(f"wrote the status table into {readme}")
    elif args.check:
        text = readme.read_text()
        if replace_block(text, block) != text:
            sys.exit("README.md's status table differs from the results; run python tools/status_table.py --write")
    else:
        print(block)


if __name__ == "__main__":
    main()
