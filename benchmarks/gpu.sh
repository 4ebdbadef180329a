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
# The shell steps are written out here; the Python steps are benchmarks/gpu_check.py (tested on CPU).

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
"${PYTHON:-python3}" "$2/benchmarks/gpu_check.py" sanity "$1/peaks.json"
EOF

# ----------------------------------------------------------------------------- the steps

say "dcct GPU check: $ROOT -> $OUT (budget ${TOTAL_S}s)"
run_step install 45 "$OUT/env.txt" bash "$WORK/install.sh"

export PYTHONPATH="$SITE:$ROOT/src${PYTHONPATH:+:$PYTHONPATH}"
export MUJOCO_GL=egl PYOPENGL_PLATFORM=egl PYTHONUNBUFFERED=1 MPLBACKEND=Agg
if [[ -z ${__EGL_VENDOR_LIBRARY_FILENAMES:-} && -f /usr/local/nvidia/share/glvnd/egl_vendor.d/10_nvidia.json ]]; then
    export __EGL_VENDOR_LIBRARY_FILENAMES=/usr/local/nvidia/share/glvnd/egl_vendor.d/10_nvidia.json
fi

run_step env 45 "$OUT/env.txt" bash "$WORK/env.sh" "$WORK" "$ROOT"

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
    read -r train_steps train_why < <("$PY" "$ROOT/benchmarks/gpu_check.py" train-steps "$train_limit" "$OUT/bench_paper.json" \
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
    run_step curve 15 "$OUT/train_log.txt" "$PY" "$ROOT/benchmarks/gpu_check.py" curve "$OUT/eval.csv" "$OUT/curve.png" \
        "dcct, FetchReach, paper preset, $(nvidia-smi --query-gpu=name --format=csv,noheader 2>/dev/null | head -1)"
else
    say "SKIP curve: no eval.csv"
    printf 'curve\tskipped\t-\t0\t0\n' >> "$STEPS_TSV"
    FAILED=1
fi
# summary.json is written last, with every step's status; its own failure only shows in the exit status.
if ! timeout 20 "$PY" "$ROOT/benchmarks/gpu_check.py" summary "$OUT" "$WORK" "$(elapsed)"; then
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
