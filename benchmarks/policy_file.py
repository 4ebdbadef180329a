"""Size, load time and per-action time of `dcct export` files, each load in a fresh interpreter.

    python benchmarks/policy_file.py RUN_DIR [--repeats 2] [--out benchmarks/results/policy_file.json]

Exports RUN_DIR's policy as .safetensors and .onnx (when the onnx extra is installed), then, in a
new Python per repeat, times `import numpy, torch, dcct.policy_file`, `dcct.load_policy(FILE)`, a
first action and the mean of 50 more on one zero observation.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _machine import write_results  # noqa: E402
from dcct.policy_file import export_policy  # noqa: E402

PROBE = """
import json, sys, time
t0 = time.perf_counter()
import numpy as np, torch, dcct.policy_file
t1 = time.perf_counter()
import dcct
policy = dcct.load_policy(sys.argv[1])
t2 = time.perf_counter()
obs = {v: np.zeros((1 if v == "saliency" else 3, policy.image_size, policy.image_size), np.uint8) for v in policy.views}
policy(obs)
t3 = time.perf_counter()
for _ in range(50):
    policy(obs)
t4 = time.perf_counter()
print(json.dumps({"imports_s": t1 - t0, "load_policy_s": t2 - t1, "first_action_ms": 1e3 * (t3 - t2),
                  "action_ms": 1e3 * (t4 - t3) / 50}))
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--out", default="benchmarks/results/policy_file.json")
    args = parser.parse_args()
    run_dir = Path(args.run_dir)
    suffixes = [".safetensors"]
    try:
        import onnxruntime  # noqa: F401
        import onnxscript  # noqa: F401

        suffixes.append(".onnx")
    except ImportError:
        pass
    rows = []
    for suffix in suffixes:
        path = run_dir / f"policy{suffix}"
        started = time.perf_counter()
        export_policy(run_dir, path)
        export_s = time.perf_counter() - started
        loads = [
            json.loads(
                subprocess.run(
                    [sys.executable, "-c", PROBE, str(path)], capture_output=True, text=True, check=True
                ).stdout
            )
            for _ in range(args.repeats)
        ]
        row = {"file": path.name, "bytes": path.stat().st_size, "export_s": export_s, "loads": loads}
        rows.append(row)
        print(
            f"{path.name}: {row['bytes'] / 1e6:.2f} MB, export {export_s:.1f} s; "
            + "; ".join(
                f"imports {r['imports_s']:.2f} s, load_policy {r['load_policy_s'] * 1e3:.0f} ms, "
                f"action {r['action_ms']:.2f} ms"
                for r in loads
            )
        )
    checkpoint = run_dir / "checkpoint.pt"
    result = {
        "run_dir": str(run_dir),
        "checkpoint_bytes": checkpoint.stat().st_size if checkpoint.exists() else None,
        "rows": rows,
    }
    write_results(args.out, result)


if __name__ == "__main__":
    main()
