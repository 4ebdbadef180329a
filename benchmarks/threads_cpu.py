"""How a training step's cost depends on torch's thread count, alone and beside a neighbour.

Runs `dcct bench` (cpu preset, Push, dcct and ferm) in four layouts on an otherwise idle machine:
one process with 1 thread; one with 2 threads; two 1-thread processes side by side; a 2-thread
process beside a 1-thread one. Prints a markdown table of the medians and writes the raw bench JSON
files into --out. This decides the default of `--threads` (docs/performance.md, "Threads").

    python benchmarks/threads_cpu.py --out benchmarks/results/threads
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

LAYOUTS: dict[str, list[int]] = {"alone-1": [1], "alone-2": [2], "pair-1+1": [1, 1], "pair-2+1": [2, 1]}


def bench(threads: int, out: Path, repeats: int) -> subprocess.Popen:
    env = {**os.environ, "OMP_NUM_THREADS": str(threads), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    command = [
        sys.executable,
        "-m",
        "dcct.cli",
        "bench",
        "--preset",
        "cpu",
        "--task",
        "push",
        "--methods",
        "dcct",
        "--repeats",
        str(repeats),
        "--warmup",
        "3",
        "--out",
        str(out),
    ]
    return subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/threads"))
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument(
        "--table-only", action="store_true", help="print the table of the JSON files in --out, run nothing"
    )
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    print("| layout | process | threads | ferm update (ms) | ferm step (ms) | dcct update (ms) | dcct step (ms) |")
    print("|---|---|---|---|---|---|---|")
    for layout, threads in LAYOUTS.items():
        files = [args.out / f"{layout}_p{i}_t{t}.json" for i, t in enumerate(threads)]
        if not args.table_only:
            procs = [bench(t, f, args.repeats) for t, f in zip(threads, files, strict=True)]
            if any(p.wait() != 0 for p in procs):
                raise SystemExit(f"error: dcct bench failed in layout {layout}")
        for i, (t, f) in enumerate(zip(threads, files, strict=True)):
            rows = {r["method"]: r for r in json.loads(f.read_text())["rows"]}
            ferm, dcct = rows["ferm"], rows["dcct"]
            print(
                f"| {layout} | {i} | {t} | {ferm['update_ms']:.0f} | {ferm['step_ms']:.0f} | "
                f"{dcct['update_ms']:.0f} | {dcct['step_ms']:.0f} |"
            )


if __name__ == "__main__":
    main()
