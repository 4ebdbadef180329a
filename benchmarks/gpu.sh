#!/usr/bin/env bash
# benchmarks/gpu.sh OUT_DIR: issue 6's GPU check on one lent NVIDIA H100, in under 8 minutes.
#
# Prepare here (network): bash tools/fetch_gpu_wheels.sh    -> .whl/ and .gl/
# Run there:  device run, carry [".whl", ".gl"], timeout_s 540:  bash benchmarks/gpu.sh "$OUT"
#
# Steps, each under `timeout` (its cap, or less when the whole budget, GPU_TOTAL_S=450 s, runs short):
#   install     45 s   carried wheels -> /tmp/site; the .gl loaders if the image lacks libEGL.so.1
#   env         45 s   nvidia-smi, versions, a render and a CUDA check, matmul peaks -> env.txt
#   bench_paper 130 s  dcct bench --preset paper --device cuda, all methods -> bench_paper.json, bench.md
#   bench_cpu   35 s   dcct bench --preset cpu --device cuda, all methods -> bench_cpu.json, bench.md
#   bench_bf16  40 s   the paper-preset bench of dcct and ferm under --sac.precision bf16 -> bench.md
#   floor       35 s   dcct floor --preset paper: FLOPs of one update per method / the matmul peaks
#   train       <=220 s  dcct on FetchReach at the paper preset, as many steps as the bench says fit
#   curve, summary (the last 25 s are kept for them) -> curve.png, summary.json
# A failed or timed-out step is reported and the next one runs; the exit status is 1 if any failed.
# OUT_DIR gets at most 8 files (the device tool returns 8): env.txt, bench.md, bench_paper.json,
# bench_cpu.json, train_log.txt (with train.csv appended), eval.csv, curve.png, summary.json.
# The training run's own directory (checkpoint, tb/) stays in /tmp/dcct-gpu/run.
set -u
set -o pipefail

if [[ $# -ne 1 ]]; then
    echo "usage: bash benchmarks/gpu.sh OUT_DIR" >&2
    exit 2
fi
mkdir -p "$1" || { echo "gpu.sh: cannot create $1" >&2; exit 2; }
OUT=$(cd "$1" && pwd)
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT" || exit 2

PY=${PYTHON:-python3}
export PYTHON=$PY
TOTAL_S=${GPU_TOTAL_S:-450}
RESERVE_S=25
SITE=/tmp/site
WORK=/tmp/dcct-gpu
RUN_DIR=$WORK/run
STEPS_TSV=$WORK/steps.tsv
PRETRAIN_ITERS=${GPU_PRETRAIN_ITERS:-500}
EVAL_EVERY=500
EVAL_EPISODES=10
T0=$(date +%s)
FAILED=0
rm -rf "$WORK" && mkdir -p "$WORK"
: > "$STEPS_TSV"

elapsed() { echo $(( $(date +%s) - T0 )); }
say() { printf '[gpu.sh %3ss] %s\n' "$(elapsed)" "$*"; }

# run_step NAME CAP_S LOGFILE CMD...: CMD under timeout, its output on stdout and appended to LOGFILE.
run_step() {
    local name=$1 cap=$2 logfile=$3
    shift 3
    local left=$(( TOTAL_S - RESERVE_S - $(elapsed) ))
    local limit=$(( cap < left ? cap : left ))
    if (( limit < 10 )); then
        say "SKIP $name: ${left}s left of the ${TOTAL_S}s budget"
        printf '%s\tskipped\t-\t0\t0\n' "$name" >> "$STEPS_TSV"
        FAILED=1
        return 1
    fi
    say "START $name (limit ${limit}s)"
    local started rc secs status
    started=$(date +%s)
    timeout -s TERM -k 10 "$limit" "$@" 2>&1 | tee -a "$logfile"
    rc=${PIPESTATUS[0]}
    secs=$(( $(date +%s) - started ))
    if (( rc == 0 )); then status=ok
    elif (( rc == 124 || rc == 137 )); then status=timeout
    else status=failed
    fi
    printf '%s\t%s\t%s\t%s\t%s\n' "$name" "$status" "$rc" "$secs" "$limit" >> "$STEPS_TSV"
    if [[ $status == ok ]]; then
        say "OK    $name in ${secs}s"
    else
        say "FAIL  $name: $status (exit $rc) after ${secs}s; going on"
        FAILED=1
    fi
    [[ $status == ok ]]
}

# ----------------------------------------------------------------------------- helper scripts

cat > "$WORK/install.sh" <<'EOF'
set -u
shopt -s nullglob
wheels=(.whl/*.whl)
if (( ${#wheels[@]} == 0 )); then
    echo "no wheels in .whl/: run tools/fetch_gpu_wheels.sh on the dev machine and carry .whl"
    exit 1
fi
echo "installing ${#wheels[@]} wheels into /tmp/site: ${wheels[*]##*/}"
"${PYTHON:-python3}" -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site "${wheels[@]}" || exit 1
if ldconfig -p | grep -q 'libEGL\.so\.1 '; then
    echo "libEGL.so.1 is in the image; .gl not needed"
else
    debs=(.gl/*.deb)
    if (( ${#debs[@]} == 0 )); then
        echo "the image has no libEGL.so.1 and no .gl/*.deb was carried: MUJOCO_GL=egl will fail"
        exit 1
    fi
    echo "unpacking the GL loaders: ${debs[*]##*/}"
    for f in "${debs[@]}"; do dpkg -x "$f" / || exit 1; done
    ldconfig
fi
EOF

cat > "$WORK/env.sh" <<'EOF'
set -u
echo "== $(date -u '+%Y-%m-%d %H:%M:%S UTC'), $(uname -srm), $(nproc) CPUs, $(free -g | awk '/Mem:/ {print $2}') GiB RAM"
timeout 20 nvidia-smi || echo "nvidia-smi failed"
echo "== EGL: MUJOCO_GL=$MUJOCO_GL; __EGL_VENDOR_LIBRARY_FILENAMES=${__EGL_VENDOR_LIBRARY_FILENAMES:-unset}"
ldconfig -p | grep -E 'libEGL|libOpenGL|libGLdispatch' | head
echo "== python"
"${PYTHON:-python3}" "$1/sanity.py" "$1/peaks.json"
EOF

cat > "$WORK/sanity.py" <<'EOF'
"""Versions and where each package comes from, one render at the paper size, CUDA, matmul peaks."""
import json
import sys
import time

import importlib
import importlib.metadata as md

print("python", sys.version.split()[0], sys.executable)
for mod, dist in [("torch", "torch"), ("numpy", "numpy"), ("mujoco", "mujoco"), ("gymnasium", "gymnasium"),
                  ("gymnasium_robotics", "gymnasium-robotics"), ("pettingzoo", "pettingzoo"),
                  ("OpenGL", "PyOpenGL"), ("glfw", "glfw"), ("cv2", None), ("matplotlib", "matplotlib"),
                  ("rich", "rich"), ("tensorboard", "tensorboard"), ("imageio", "imageio"), ("PIL", "pillow")]:
    try:
        m = importlib.import_module(mod)
        version = getattr(m, "__version__", None) or (md.version(dist) if dist else "?")
        print(f"  {mod:20s} {version:14s} {m.__file__}")
    except Exception as exc:  # report every missing one, then fail below
        print(f"  {mod:20s} MISSING: {type(exc).__name__}: {exc}")
import dcct.envs  # noqa: E402  (MUJOCO_GL=egl is set, so importing mujoco above was safe)
import cv2  # noqa: E402

print("  cv2.saliency:", "yes (OpenCV contrib)" if hasattr(cv2, "saliency") else "no: dcct uses its numpy spectral residual")

import numpy as np
import torch

from dcct.envs import make_env

env = make_env("reach")  # all three views at 100 px, as the paper preset renders them
obs, _ = env.reset(seed=0)
for _ in range(5):
    env.step(np.zeros(4, np.float32))
started = time.perf_counter()
for _ in range(50):
    obs, *_ = env.step(np.random.uniform(-1, 1, 4).astype(np.float32))
env_ms = (time.perf_counter() - started) / 50 * 1000
env.close()
print("render:", {k: (tuple(v.shape), round(float(v.mean()), 1)) for k, v in obs.items()}, f"{env_ms:.1f} ms/env step")
assert all(float(v.std()) > 0 for v in obs.values()), "a view rendered as a flat image"

assert torch.cuda.is_available(), "torch sees no CUDA device"
dev = torch.device("cuda")
p = torch.cuda.get_device_properties(dev)
print(f"cuda: {p.name}, {p.multi_processor_count} SMs, {p.total_memory / 2**30:.0f} GiB, torch {torch.__version__}, "
      f"CUDA {torch.version.cuda}, cuDNN {torch.backends.cudnn.version()}; "
      f"matmul TF32 {torch.backends.cuda.matmul.allow_tf32}, cuDNN TF32 {torch.backends.cudnn.allow_tf32}")


def peak(dtype: torch.dtype, tf32: bool, n: int = 8192, reps: int = 10) -> float:
    old = torch.backends.cuda.matmul.allow_tf32
    torch.backends.cuda.matmul.allow_tf32 = tf32
    a = torch.randn(n, n, device=dev, dtype=dtype)
    b = torch.randn(n, n, device=dev, dtype=dtype)
    for _ in range(3):
        a @ b
    torch.cuda.synchronize()
    started = time.perf_counter()
    for _ in range(reps):
        a @ b
    torch.cuda.synchronize()
    torch.backends.cuda.matmul.allow_tf32 = old
    return 2 * n**3 * reps / (time.perf_counter() - started)


peaks = {"fp32": peak(torch.float32, False), "tf32": peak(torch.float32, True), "bf16": peak(torch.bfloat16, False)}
print("matmul peaks (8192^3, TFLOP/s):", {k: round(v / 1e12, 1) for k, v in peaks.items()})
with open(sys.argv[1], "w") as f:
    json.dump({"peak_flops": peaks, "sanity_env_ms": env_ms, "device": p.name}, f)
EOF

cat > "$WORK/train_steps.py" <<'EOF'
"""How many training steps fit in the time given, from the dcct row of bench_paper.json."""
import json
import sys

limit_s, bench_path, pretrain_iters, eval_every, eval_episodes = sys.argv[1:6]
limit_s, pretrain_iters, eval_every, eval_episodes = float(limit_s), int(pretrain_iters), int(eval_every), int(eval_episodes)
init_random, low, high = 1000, 1500, 6000
try:
    row = next(r for r in json.load(open(bench_path))["rows"] if r["method"] == "dcct")
    env_ms, step_ms, pretrain_ms = row["env_ms"], row["step_ms"], row["pretrain_ms"] or row["update_ms"]
except Exception as exc:
    print(3000, f"(no dcct row in {bench_path}: {exc}; default)")
    sys.exit()


def cost_s(steps: int) -> float:
    fixed = 30 + 600 * env_ms / 1000 + pretrain_iters * pretrain_ms / 1000  # start, 10 demos, CURL
    evals = (steps // eval_every + 1) * eval_episodes * 50 * (env_ms + 5) / 1000
    return fixed + evals + (init_random * env_ms + (steps - init_random) * step_ms) / 1000


steps = low
while steps + eval_every <= high and cost_s(steps + eval_every) <= 0.85 * limit_s:
    steps += eval_every
print(steps, f"(estimated {cost_s(steps):.0f} s of {limit_s:.0f} s: env {env_ms:.1f} ms, step {step_ms:.1f} ms, "
      f"CURL {pretrain_ms:.1f} ms from {bench_path})")
EOF

cat > "$WORK/curve.py" <<'EOF'
"""curve.png from eval.csv."""
import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

eval_csv, png, title = sys.argv[1:4]
rows = list(csv.DictReader(open(eval_csv)))
if not rows:
    sys.exit(f"{eval_csv} has no rows")
step = [int(r["step"]) for r in rows]
fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=120)
ax.plot(step, [float(r["success_last"]) for r in rows], "o-", label="success (last step)")
ax.plot(step, [float(r["success_any"]) for r in rows], "s--", label="success (any step)")
ax.set(xlabel="env steps", ylabel="success rate", ylim=(-0.02, 1.02), title=title)
ax2 = ax.twinx()
ax2.plot(step, [float(r["mean_return"]) for r in rows], color="grey", alpha=0.6, label="mean return")
ax2.set_ylabel("mean return")
lines = ax.get_legend_handles_labels()
lines2 = ax2.get_legend_handles_labels()
ax.legend(lines[0] + lines2[0], lines[1] + lines2[1], loc="center right", fontsize=8)
fig.tight_layout()
fig.savefig(png)
print("wrote", png)
EOF

cat > "$WORK/summary.py" <<'EOF'
"""summary.json: the steps, issue 6's ratios, the floor and the training run, in one file."""
import csv
import json
import statistics
import sys
from pathlib import Path

out, work, total_s = Path(sys.argv[1]), Path(sys.argv[2]), float(sys.argv[3])


def load(path: Path):
    try:
        return json.loads(path.read_text())
    except Exception:
        return None


steps = []
for line in (work / "steps.tsv").read_text().splitlines():
    name, status, rc, secs, limit = line.split("\t")
    steps.append({"step": name, "status": status, "exit": rc, "seconds": int(secs), "limit_s": int(limit)})
summary = {"ok": all(s["status"] == "ok" for s in steps), "elapsed_s": total_s, "steps": steps}
peaks = load(work / "peaks.json")
if peaks:
    summary["device"] = peaks["device"]
    summary["matmul_peak_tflops"] = {k: round(v / 1e12, 1) for k, v in peaks["peak_flops"].items()}

from dcct.paper import paper_ratio_to_ferm

target, paper = 1.5, paper_ratio_to_ferm("dcct")
summary["issue6"] = {"target": "dcct step_ms <= 1.5 x ferm step_ms, at the cpu and paper presets",
                     "paper_ratio": round(paper, 2)}
for preset in ("paper", "cpu"):
    bench = load(out / f"bench_{preset}.json")
    if not bench:
        summary["issue6"][preset] = "no results"
        continue
    rows = {r["method"]: r for r in bench["rows"]}
    ratio = rows["dcct"]["step_ms"] / rows["ferm"]["step_ms"] if "dcct" in rows and "ferm" in rows else None
    summary["issue6"][preset] = {
        "device": bench["device"], "dcct_step_ms": rows.get("dcct", {}).get("step_ms"),
        "ferm_step_ms": rows["ferm"]["step_ms"], "ratio": ratio,
        "meets_target": None if ratio is None else ratio <= target,
        "rows": {m: {k: (round(v, 2) if isinstance(v, float) else v) for k, v in r.items()
                     if k in ("env_ms", "update_ms", "step_ms", "pretrain_ms", "peak_mem_mb", "ratio_to_ferm")}
                 for m, r in rows.items()},
    }
floor = load(work / "floor.json")
if floor:
    summary["floor"] = floor

run = work / "run"
train = {"run_dir": str(run)}
evals = list(csv.DictReader(open(run / "eval.csv"))) if (run / "eval.csv").exists() else []
if evals:
    train["evaluations"] = len(evals)
    train["last_eval"] = evals[-1]
rows = list(csv.DictReader(open(run / "train.csv"))) if (run / "train.csv").exists() else []
sps = [float(r["steps_per_s"]) for r in rows if int(r["step"]) > 1100 and r.get("steps_per_s")]
if sps:
    train["ms_per_updating_step_median"] = round(1000 / statistics.median(sps), 2)
    train["ms_per_updating_step_note"] = "from train.csv windows after the 1000 random steps (act, env step, update)"
run_summary = load(run / "summary.json")
if run_summary:
    train.update(finished=run_summary["finished"], steps=run_summary["steps"], metrics=run_summary["metrics"],
                 timers=run_summary["timers"], pretrain_iterations=run_summary["pretrain_iterations"],
                 versions=run_summary["versions"])
else:
    train["finished"] = False
summary["train"] = train
(out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
print(json.dumps({"ok": summary["ok"], "issue6": {p: (v if isinstance(v, str) else
      {k: v[k] for k in ("dcct_step_ms", "ferm_step_ms", "ratio", "meets_target")})
      for p, v in summary["issue6"].items() if p in ("paper", "cpu")},
      "train": {k: train.get(k) for k in ("steps", "finished", "ms_per_updating_step_median")},
      "last_eval": train.get("last_eval")}, indent=1))
EOF

# ----------------------------------------------------------------------------- the steps

say "dcct GPU check: $ROOT -> $OUT (budget ${TOTAL_S}s)"
run_step install 45 "$OUT/env.txt" bash "$WORK/install.sh"

export PYTHONPATH="$SITE:$ROOT/src${PYTHONPATH:+:$PYTHONPATH}"
export MUJOCO_GL=egl PYOPENGL_PLATFORM=egl PYTHONUNBUFFERED=1 MPLBACKEND=Agg
if [[ -z ${__EGL_VENDOR_LIBRARY_FILENAMES:-} && -f /usr/local/nvidia/share/glvnd/egl_vendor.d/10_nvidia.json ]]; then
    export __EGL_VENDOR_LIBRARY_FILENAMES=/usr/local/nvidia/share/glvnd/egl_vendor.d/10_nvidia.json
fi

run_step env 45 "$OUT/env.txt" bash "$WORK/env.sh" "$WORK"

echo "## dcct bench --preset paper --device cuda --repeats 10 --warmup 3 (all methods)" >> "$OUT/bench.md"
run_step bench_paper 130 "$OUT/bench.md" \
    "$PY" -m dcct.cli bench --preset paper --device cuda --repeats 10 --warmup 3 --out "$OUT/bench_paper.json"
printf '\n## dcct bench --preset cpu --device cuda --repeats 10 --warmup 3 (all methods)\n' >> "$OUT/bench.md"
run_step bench_cpu 35 "$OUT/bench.md" \
    "$PY" -m dcct.cli bench --preset cpu --device cuda --repeats 10 --warmup 3 --out "$OUT/bench_cpu.json"
printf '\n## dcct bench --preset paper --device cuda --sac.precision bf16 (dcct, ferm)\n' >> "$OUT/bench.md"
run_step bench_bf16 40 "$OUT/bench.md" \
    "$PY" -m dcct.cli bench --preset paper --device cuda --methods dcct --repeats 10 --warmup 3 --sac.precision bf16
printf '\n## dcct floor --preset paper --device cuda: FLOPs of one update over the matmul peaks\n' >> "$OUT/bench.md"
floor_bench=()
[[ -f $OUT/bench_paper.json ]] && floor_bench=(--bench "$OUT/bench_paper.json")  # measured/floor beside it
run_step floor 35 "$OUT/bench.md" \
    "$PY" -m dcct.cli floor --preset paper --device cuda --methods dcct,dcct-2view,cnn-only,svea-cnn,svea-vit \
    "${floor_bench[@]}" --out "$WORK/floor.json"

# Training: what is left of the budget (at most 220 s), and as many steps as the bench says fit.
left=$(( TOTAL_S - RESERVE_S - $(elapsed) ))
train_limit=$(( left < 220 ? left : 220 ))
if [[ -n ${GPU_TRAIN_STEPS:-} ]]; then
    train_steps=$GPU_TRAIN_STEPS
    say "training steps: $train_steps (GPU_TRAIN_STEPS)"
else
    read -r train_steps train_why < <("$PY" "$WORK/train_steps.py" "$train_limit" "$OUT/bench_paper.json" \
        "$PRETRAIN_ITERS" "$EVAL_EVERY" "$EVAL_EPISODES" 2>&1)
    [[ $train_steps =~ ^[0-9]+$ ]] || { train_why="(estimate failed: $train_steps $train_why)"; train_steps=3000; }
    say "training steps: $train_steps $train_why"
fi
{
    echo "## dcct train --preset paper --task reach --method dcct --steps $train_steps --pretrain-iters $PRETRAIN_ITERS"
    echo "## (limit ${train_limit}s; eval every $EVAL_EVERY steps, $EVAL_EPISODES episodes; run dir $RUN_DIR)"
} > "$OUT/train_log.txt"
run_step train "$train_limit" "$OUT/train_log.txt" \
    "$PY" -m dcct.cli train --preset paper --task reach --method dcct --device cuda --steps "$train_steps" \
    --pretrain-iters "$PRETRAIN_ITERS" --eval-every "$EVAL_EVERY" --eval-episodes "$EVAL_EPISODES" \
    --video-every 0 --checkpoint-every 1000000 --out "$RUN_DIR" --quiet
if [[ -f $RUN_DIR/eval.csv ]]; then
    cp "$RUN_DIR/eval.csv" "$OUT/eval.csv"
fi
if [[ -f $RUN_DIR/train.csv ]]; then
    printf '\n## train.csv\n' >> "$OUT/train_log.txt"
    cat "$RUN_DIR/train.csv" >> "$OUT/train_log.txt"
fi

# The reserve is for these two: give them their own small budget.
TOTAL_S=$(( TOTAL_S + RESERVE_S ))
RESERVE_S=0
if [[ -f $OUT/eval.csv ]]; then
    run_step curve 15 "$OUT/train_log.txt" "$PY" "$WORK/curve.py" "$OUT/eval.csv" "$OUT/curve.png" \
        "dcct, FetchReach, paper preset, $(nvidia-smi --query-gpu=name --format=csv,noheader 2>/dev/null | head -1)"
else
    say "SKIP curve: no eval.csv"
    printf 'curve\tskipped\t-\t0\t0\n' >> "$STEPS_TSV"
    FAILED=1
fi
# summary.json is written last, with every step's status; its own failure only shows in the exit status.
if ! timeout 20 "$PY" "$WORK/summary.py" "$OUT" "$WORK" "$(elapsed)"; then
    say "FAIL  summary"
    FAILED=1
fi

say "done in $(elapsed)s; files in $OUT: $(ls "$OUT" | tr '\n' ' ')"
if (( FAILED )); then
    say "some steps failed:"
    awk -F'\t' '$2 != "ok" {print "  " $1 ": " $2 " (exit " $3 ")"}' "$STEPS_TSV"
    exit 1
fi
exit 0
