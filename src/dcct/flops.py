"""`dcct floor`: the least time one agent update could take, from its FLOPs and the device's peak.

floor (ms) = FLOPs of one update / the device's measured matmul FLOP/s. The FLOPs are counted by
`torch.utils.flop_counter.FlopCounterMode` around real `agent.update` calls, averaged over one
period of the actor/target schedule. It counts matmuls, convolutions and attention, forward and
backward; elementwise ops, normalisation, Adam, the EMAs and the crop are not counted, so the floor
is a lower bound.

Every counted op is linear in the batch size (per-sample convs, token matmuls, attention, and the
weight-gradient matmuls that sum over the batch), so the count runs at a small `count_batch` and is
scaled to the preset's batch. That makes the paper preset countable on a laptop CPU in seconds.
`tests/test_flops.py` checks the linearity.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import torch
from torch.utils.flop_counter import FlopCounterMode, sdpa_backward_flop_count, sdpa_flop_count

from dcct.bench import device_sync, filled_trainer, update_cycle
from dcct.errors import DcctError
from dcct.methods import get_pixel_method
from dcct.train.config import TrainConfig, preset
from dcct.train.run_dir import device_name, resolve_device


@dataclass
class UpdateFlops:
    method: str
    gflop_per_update: float
    """Counted GFLOPs of one update at the preset's batch size (mean over one schedule period)."""
    by_op_gflop: dict[str, float]
    """The same, split by op (convolution, mm, addmm, bmm, attention; forward and backward)."""
    batch_size: int
    count_batch: int
    """The batch the count actually ran at (scaled up linearly to `batch_size`)."""
    ratio_to_ferm: float = float("nan")


def _cpu_attention_flops(query: Any, key: Any, value: Any, *args: Any, out_val: Any = None, **kwargs: Any) -> int:
    return int(sdpa_flop_count(query, key, value))  # type: ignore[no-untyped-call]  # torch's counters are unannotated


def _cpu_attention_backward_flops(
    grad_out: Any, query: Any, key: Any, value: Any, *args: Any, out_val: Any = None, **kwargs: Any
) -> int:
    return int(sdpa_backward_flop_count(grad_out, query, key, value))  # type: ignore[no-untyped-call]  # as above


#: PyTorch's counter knows the CUDA attention kernels but not the CPU one; count it the same way.
CPU_ATTENTION_FLOPS = {
    torch.ops.aten._scaled_dot_product_flash_attention_for_cpu: _cpu_attention_flops,
    torch.ops.aten._scaled_dot_product_flash_attention_for_cpu_backward: _cpu_attention_backward_flops,
}


def update_flops(config: TrainConfig, count_batch: int = 8) -> UpdateFlops:
    """Count the FLOPs of one update of `config`'s method, run at `count_batch` and scaled to its batch size."""
    batch_size = config.sac.batch_size
    count_batch = min(count_batch, batch_size)
    if count_batch < 1:
        raise DcctError(f"count batch must be >= 1, got {count_batch}")
    config = config.with_overrides({"sac.batch_size": count_batch, "replay_capacity": max(1000, 4 * count_batch)})
    period = update_cycle(config)
    with filled_trainer(config) as (trainer, _env):
        buffer = trainer.buffer

        def update() -> None:
            trainer.update_agent(buffer.sample(count_batch))

        for _ in range(period):  # lazy initialisation, not counted
            update()
        with FlopCounterMode(display=False, custom_mapping=CPU_ATTENTION_FLOPS) as counter:
            for _ in range(period):
                update()
    scale = batch_size / count_batch / period
    by_op = {
        str(op).removeprefix("aten."): n * scale / 1e9 for op, n in counter.get_flop_counts().get("Global", {}).items()
    }
    return UpdateFlops(config.method, counter.get_total_flops() * scale / 1e9, by_op, batch_size, count_batch)


def matmul_peak(
    device: torch.device, dtype: torch.dtype = torch.float32, size: int | None = None, repeats: int = 10
) -> float:
    """Measured FLOP/s of a large square matmul on `device` (the mean after 3 warm-ups)."""
    n = size or (8192 if device.type == "cuda" else 2048)
    a = torch.randn(n, n, device=device, dtype=dtype)
    b = torch.randn(n, n, device=device, dtype=dtype)
    for _ in range(3):
        a @ b
    device_sync(device)
    started = time.perf_counter()
    for _ in range(repeats):
        a @ b
    device_sync(device)
    return 2 * n**3 * repeats / (time.perf_counter() - started)


def run_floor(
    preset_name: str,
    methods: Sequence[str],
    device: str = "auto",
    task: str = "reach",
    count_batch: int = 8,
    overrides: dict[str, Any] | None = None,
    echo: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Count every method's update FLOPs (ferm always, the reference) and the device's fp32 matmul peak."""
    dev = resolve_device(device)
    for method in methods:
        get_pixel_method(method, "dcct floor")
    rows: dict[str, UpdateFlops] = {}
    for method in dict.fromkeys(["ferm", *methods]):
        config = preset(preset_name, task, method).with_overrides({**(overrides or {}), "device": device})
        echo(f"counting {method} ...")
        rows[method] = update_flops(config, count_batch)
    for r in rows.values():
        r.ratio_to_ferm = r.gflop_per_update / rows["ferm"].gflop_per_update
    echo("measuring the matmul peak ...")
    peaks = {"fp32": matmul_peak(dev, torch.float32)}
    if dev.type == "cuda":
        torch.backends.cuda.matmul.allow_tf32 = True
        peaks["tf32"] = matmul_peak(dev, torch.float32)
        torch.backends.cuda.matmul.allow_tf32 = False
        peaks["bf16"] = matmul_peak(dev, torch.bfloat16)
    return {
        "preset": preset_name,
        "task": task,
        "device": device_name(dev),
        "torch": torch.__version__,
        "threads": torch.get_num_threads(),
        "overrides": overrides or {},
        "peak_gflops": {k: v / 1e9 for k, v in peaks.items()},
        "rows": [
            {**asdict(r), **{f"floor_ms_{k}": r.gflop_per_update * 1e9 / p * 1000 for k, p in peaks.items()}}
            for r in rows.values()
        ],
    }


def format_floor(results: dict[str, Any], measured_update_ms: dict[str, float] | None = None) -> str:
    """The floor table as Markdown; with `measured_update_ms` (e.g. from a `dcct bench` JSON), the gap too."""
    peaks = results["peak_gflops"]
    measured = measured_update_ms or {}
    head = ["method", "GFLOP per update", "ratio to ferm", *[f"floor ms ({k})" for k in peaks]]
    if measured:
        head += ["measured update (ms)", "measured / floor (fp32)"]
    lines = [
        f"`dcct floor`, preset {results['preset']}, on {results['device']} (torch {results['torch']}, "
        f"{results['threads']} threads); matmul peak " + ", ".join(f"{k} {v:,.0f} GFLOP/s" for k, v in peaks.items()),
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for r in results["rows"]:
        cells = [r["method"], f"{r['gflop_per_update']:.4g}", f"{r['ratio_to_ferm']:.2f}"]
        cells += [f"{r[f'floor_ms_{k}']:.1f}" for k in peaks]
        if measured:
            m = measured.get(r["method"])
            cells += ["–", "–"] if m is None else [f"{m:.1f}", f"{m / r['floor_ms_fp32']:.1f}"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
