"""Issue 6's measurements on one machine: the bench of every method, the execution options, the floor,
and how the cost grows with batch size, image size and number of views.

    MUJOCO_GL=egl python benchmarks/perf_cpu.py                 # about 20 minutes on the 2-core dev box
    MUJOCO_GL=egl python benchmarks/perf_cpu.py --quick         # tiny sizes, a smoke test of the script
    MUJOCO_GL=egl python benchmarks/perf_cpu.py --only options  # one part (bench, repeat, options, paper,
                                                                # floor, scaling)

Everything runs in this one process, one measurement after another; run it on an idle machine. It
writes benchmarks/results/perf_<device>.json (every raw result) and docs/results/perf_<device>.md.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from _machine import describe_machine
from dcct.bench import QUICK_OVERRIDES, BenchConfig, format_table, run_bench
from dcct.flops import format_floor, run_floor
from dcct.methods import METHODS

ROOT = Path(__file__).resolve().parent.parent
PARTS = ("bench", "repeat", "options", "paper", "floor", "scaling")


def bench(
    preset: str, methods: tuple[str, ...], overrides: dict[str, Any], repeats: int, warmup: int
) -> dict[str, Any]:
    return run_bench(
        BenchConfig(preset=preset, methods=methods, repeats=repeats, warmup=warmup, overrides=overrides),
        echo=lambda _: None,
    )


def rows_by_method(results: dict[str, Any]) -> dict[str, dict[str, Any]]:
    return {r["method"]: r for r in results["rows"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--only", default=",".join(PARTS), help="comma-separated parts: " + ", ".join(PARTS))
    parser.add_argument("--name", default="cpu", help="suffix of the output files (default cpu)")
    args = parser.parse_args()
    parts = [p for p in args.only.split(",") if p]
    unknown = sorted(set(parts) - set(PARTS))
    if unknown:
        parser.error(f"unknown part(s) {', '.join(unknown)}; choose from {', '.join(PARTS)}")
    quick = QUICK_OVERRIDES if args.quick else {}
    repeats, warmup = (3, 1) if args.quick else (20, 5)
    out_json = ROOT / "benchmarks" / "results" / f"perf_{args.name}{'_quick' if args.quick else ''}.json"
    out_md = ROOT / "docs" / "results" / f"perf_{args.name}{'_quick' if args.quick else ''}.md"
    results: dict[str, Any] = json.loads(out_json.read_text()) if out_json.exists() else {}
    results["machine"] = describe_machine()
    started = time.perf_counter()

    def log(text: str) -> None:
        print(f"[{time.perf_counter() - started:6.0f} s] {text}", flush=True)

    if "bench" in parts:
        log("bench: every method, cpu preset")
        results["bench"] = bench("cpu", tuple(METHODS), quick, repeats, warmup)
    if "repeat" in parts:
        log("repeat: ferm and dcct twice more, for the spread of the ratio")
        results["repeat"] = [bench("cpu", ("dcct",), quick, repeats, warmup) for _ in range(2)]
    if "options" in parts:
        results["options"] = {}
        for name, option in (
            ("overlap_env", {"overlap_env": True}),
            ("bf16", {"sac.precision": "bf16"}),
            ("compile", {"sac.compile": True}),
        ):
            log(f"options: ferm and dcct with {option}")
            results["options"][name] = bench(
                "cpu", ("dcct",), {**quick, **option}, repeats, warmup + (5 if name == "compile" else 0)
            )
    if "paper" in parts:
        log("paper: ferm and dcct at the paper preset (3 repeats after 1 warm-up)")
        results["paper"] = bench("paper", ("dcct",), quick, 3, 1)
    if "floor" in parts:
        log("floor: FLOPs of one update, both presets")
        results["floor"] = {
            p: run_floor(p, tuple(METHODS), overrides=quick, echo=lambda _: None) for p in ("cpu", "paper")
        }
    if "scaling" in parts:
        results["scaling"] = []
        batches, crops = ((4, 8), (40, 44)) if args.quick else ((32, 64, 128), (40, 56, 72))
        settings = [{"sac.batch_size": b} for b in batches]
        settings += [{"image_size": c + 8, "crop_size": c} for c in crops]
        for setting in settings:
            log(f"scaling: {setting}")
            overrides = {**quick, **setting}
            timing = bench("cpu", ("dcct", "dcct-2view"), overrides, max(3, repeats // 2), max(1, warmup // 2))
            flops = run_floor("cpu", ("dcct", "dcct-2view"), overrides=overrides, echo=lambda _: None)
            results["scaling"].append({"setting": setting, "bench": timing, "floor": flops})

    results["seconds"] = time.perf_counter() - started
    out_json.parent.mkdir(parents=True, exist_ok=True)
    out_json.write_text(json.dumps(results, indent=2) + "\n")
    out_md.parent.mkdir(parents=True, exist_ok=True)
    out_md.write_text(markdown(results))
    log(f"wrote {out_json.relative_to(ROOT)} and {out_md.relative_to(ROOT)}")


def markdown(results: dict[str, Any]) -> str:
    m = results["machine"]
    lines = [
        "# Performance measurements (generated by benchmarks/perf_cpu.py)",
        "",
        f"Machine: {m.get('cpu')}, {m.get('cores')} cores, torch {m.get('torch')}, device {m.get('device')}, "
        f"MUJOCO_GL={m.get('mujoco_gl')}. Raw results: benchmarks/results/ (same name, .json).",
        "",
    ]
    if "bench" in results:
        lines += ["## Every method, cpu preset", "", format_table(results["bench"]), ""]
    if "repeat" in results and "bench" in results:
        ratios = [rows_by_method(results["bench"])["dcct"]["ratio_to_ferm"]]
        ratios += [rows_by_method(r)["dcct"]["ratio_to_ferm"] for r in results["repeat"]]
        lines += [
            "## Spread of dcct's ratio to ferm (three bench runs in a row)",
            "",
            "ratios: " + ", ".join(f"{r:.2f}" for r in ratios),
            "",
        ]
    if "options" in results:
        lines += [
            "## Execution options, ferm and dcct, cpu preset",
            "",
            "| option | ferm update (ms) | ferm step (ms) | dcct update (ms) | dcct step (ms) | dcct / ferm (step) |",
            "|---|---|---|---|---|---|",
        ]
        base = {"none (fp32, plain loop)": results.get("bench")} if "bench" in results else {}
        for name, res in {**base, **results["options"]}.items():
            rows = rows_by_method(res)
            f, d = rows["ferm"], rows["dcct"]
            lines.append(
                f"| {name} | {f['update_ms']:.1f} | {f['step_ms']:.1f} | {d['update_ms']:.1f} | {d['step_ms']:.1f} "
                f"| {d['ratio_to_ferm']:.2f} |"
            )
        lines.append("")
    if "paper" in results:
        lines += ["## ferm and dcct, paper preset", "", format_table(results["paper"]), ""]
    if "floor" in results:
        for preset, floor in results["floor"].items():
            measured = None
            if preset == "cpu" and "bench" in results:
                measured = {r["method"]: r["update_ms"] for r in results["bench"]["rows"]}
            if preset == "paper" and "paper" in results:
                measured = {r["method"]: r["update_ms"] for r in results["paper"]["rows"]}
            lines += [f"## The floor, {preset} preset", "", format_floor(floor, measured), ""]
    if "scaling" in results:
        lines += [
            "## Cost against batch size, image size and views (dcct: 3 views, dcct-2view: 2)",
            "",
            "| setting | method | GFLOP per update | update (ms) | training step (ms) |",
            "|---|---|---|---|---|",
        ]
        for entry in results["scaling"]:
            timing, flops = rows_by_method(entry["bench"]), rows_by_method(entry["floor"])
            setting = ", ".join(f"{k} {v}" for k, v in entry["setting"].items())
            for method in ("ferm", "dcct", "dcct-2view"):
                t, f = timing[method], flops[method]
                lines.append(
                    f"| {setting} | {method} | {f['gflop_per_update']:.4g} | {t['update_ms']:.1f} | "
                    f"{t['step_ms']:.1f} |"
                )
        lines.append("")
    lines.append(f"The whole script took {results['seconds'] / 60:.1f} min.")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
