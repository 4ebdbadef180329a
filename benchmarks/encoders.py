"""Time every encoder's forward + backward pass, and the design trade-offs of the lite ViT.

Sections:
  paper           every method's encoder, `paper` preset, 84 px crops, batch 128
  paper-variants  dcct at 84 px / batch 128: flatten vs mean fusion, 441 vs 121 tokens (first stride 1 vs 2)
  cpu             every method's encoder, `cpu` preset, 56 px crops, batch 64
  cpu-candidates  lite ViT shapes considered for the `cpu` preset (56 px, batch 64)

Each row is the median (and min) over `repeats` timed fwd+bwd passes after `warmup` untimed ones,
timed round-robin within a section so that a neighbour's load hits every row alike. `load` is the
highest 1-minute load average seen while the row ran: on a shared 2-core box another job slows a
2-thread torch run several times over, so compare rows of one run, and trust `min` more than
`median` when the load is high. The loss is the mean square of the features, so the backward
reaches every parameter.

    .venv/bin/python benchmarks/encoders.py [--quick] [--out benchmarks/results/encoders.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import torch

from dcct.methods import METHODS, get_method
from dcct.models import CPU, PAPER, EncoderConfig, TransformerConfig, make_encoder
from dcct.models.fusion import LateFusionEncoder
from dcct.views import VIEW_CHANNELS

PAPER_METHODS = ("dcct", "ferm", "svea-cnn", "svea-vit", "patch16", "patch8", "cnn-only")
CPU_METHODS = ("dcct", "dcct-2view", "ferm", "svea-cnn", "svea-vit", "patch16", "patch8", "cnn-only")

#: (label, overrides of the `paper` preset) for dcct at 84 px: what fusion and token count cost.
PAPER_VARIANTS: tuple[tuple[str, dict], ...] = (
    ("stride 1 (441 tok), mean", {"fusion": "mean"}),
    ("stride 2 (121 tok), flatten", {"first_conv_stride": 2}),
    ("stride 2 (121 tok), mean", {"first_conv_stride": 2, "fusion": "mean"}),
)

#: (label, overrides of the `paper` preset) for dcct at 56 px: the shapes considered for `cpu`.
CPU_CANDIDATES: tuple[tuple[str, dict], ...] = (
    ("d64 s1 f64 L1 (196 tok)", {"transformer": TransformerConfig(embed_dim=64, depth=1)}),
    (
        "d64 s2 f32 L1 (cpu preset)",
        {"transformer": TransformerConfig(embed_dim=64, depth=1), "first_conv_stride": 2, "tokenizer_filters": 32},
    ),
    (
        "d64 s2 f32 L1 mean",
        {
            "transformer": TransformerConfig(embed_dim=64, depth=1),
            "first_conv_stride": 2,
            "tokenizer_filters": 32,
            "fusion": "mean",
        },
    ),
    (
        "d64 s2 f32 L2",
        {"transformer": TransformerConfig(embed_dim=64, depth=2), "first_conv_stride": 2, "tokenizer_filters": 32},
    ),
    (
        "d64 s2 f16 L1",
        {"transformer": TransformerConfig(embed_dim=64, depth=1), "first_conv_stride": 2, "tokenizer_filters": 16},
    ),
    ("d32 s1 f32 L1 (196 tok)", {"transformer": TransformerConfig(embed_dim=32, depth=1)}),
    ("d32 s2 f32 L1", {"transformer": TransformerConfig(embed_dim=32, depth=1), "first_conv_stride": 2}),
    (
        "d32 s2 f16 L1",
        {"transformer": TransformerConfig(embed_dim=32, depth=1), "first_conv_stride": 2, "tokenizer_filters": 16},
    ),
    (
        "d32 s2 f16 L1 mean",
        {
            "transformer": TransformerConfig(embed_dim=32, depth=1),
            "first_conv_stride": 2,
            "tokenizer_filters": 16,
            "fusion": "mean",
        },
    ),
)


def random_obs(views: Sequence[str], batch: int, size: int) -> dict[str, torch.Tensor]:
    return {v: torch.randint(0, 256, (batch, VIEW_CHANNELS[v], size, size), dtype=torch.uint8) for v in views}


@dataclasses.dataclass
class Case:
    """One encoder to time: a method's encoder under a config, at a crop size and batch."""

    section: str
    label: str
    method: str
    config: EncoderConfig
    size: int
    batch: int


def fwd_bwd_seconds(encoder: torch.nn.Module, obs: dict[str, torch.Tensor]) -> float:
    encoder.zero_grad(set_to_none=True)
    start = time.perf_counter()
    encoder(obs).pow(2).mean().backward()
    return time.perf_counter() - start


def measure_group(cases: Sequence[Case], repeats: int, warmup: int) -> list[dict]:
    """Time the cases round-robin (A, B, C, A, B, C, ...), so a neighbour's load hits all alike."""
    built = []
    for case in cases:
        torch.manual_seed(0)
        encoder = make_encoder(METHODS[case.method], case.size, case.config)
        built.append((encoder, random_obs(encoder.views, case.batch, case.size)))
    times: list[list[float]] = [[] for _ in cases]
    loads: list[float] = []
    for i in range(warmup + repeats):
        for k, (encoder, obs) in enumerate(built):
            seconds = fwd_bwd_seconds(encoder, obs)
            if i >= warmup:
                times[k].append(seconds)
        loads.append(os.getloadavg()[0])
    return [describe(case, encoder, t, loads) for case, (encoder, _), t in zip(cases, built, times, strict=True)]


def describe(case: Case, encoder: torch.nn.Module, times: list[float], loads: list[float]) -> dict:
    row = {
        "section": case.section,
        "label": case.label,
        "method": case.method,
        "encoder": get_method(case.method).encoder,
        "views": list(encoder.views),
        "image_size": case.size,
        "batch": case.batch,
        "params": sum(p.numel() for p in encoder.parameters()),
        "tokens_per_view": None,
        "fusion_params": None,
        "median_s": statistics.median(times),
        "min_s": min(times),
        "max_loadavg_1m": max(loads),
        "times_s": times,
        "config": dataclasses.asdict(case.config),
    }
    if isinstance(encoder, LateFusionEncoder):
        row["tokens_per_view"] = next(iter(encoder.streams.values())).num_tokens
        row["fusion_params"] = sum(p.numel() for p in encoder.fusion.parameters())
    print(
        f"{case.section:15s} {case.label:30s} {case.size:4d} {case.batch:4d} {str(row['tokens_per_view'] or '-'):>5s} "
        f"{row['params'] / 1e6:8.2f} {(row['fusion_params'] or 0) / 1e6:8.2f} "
        f"{row['median_s']:9.3f} {row['min_s']:8.3f} {row['max_loadavg_1m']:5.2f}",
        flush=True,
    )
    return row


def machine() -> dict:
    try:
        lscpu = subprocess.run(["lscpu"], capture_output=True, text=True, check=False).stdout
        model = next(
            (line.split(":", 1)[1].strip() for line in lscpu.splitlines() if line.startswith("Model name")), ""
        )
    except OSError:
        model = ""
    return {
        "cpu_model": model or platform.processor(),
        "logical_cpus": os.cpu_count(),
        "torch_threads": torch.get_num_threads(),
        "torch": torch.__version__,
        "python": platform.python_version(),
        "platform": platform.platform(),
    }


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/encoders.json"))
    parser.add_argument("--quick", action="store_true", help="1 timed pass for paper rows, 3 for cpu rows")
    parser.add_argument("--threads", type=int, default=2, help="torch.set_num_threads (default 2)")
    parser.add_argument("--skip-paper", action="store_true", help="skip the slow paper-preset sections")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    paper_repeats, cpu_repeats = (1, 3) if args.quick else (3, 10)

    print(
        f"{'section':15s} {'encoder':30s} {'px':>4s} {'B':>4s} {'tok':>5s} {'Mparams':>8s} {'Mfusion':>8s} "
        f"{'median s':>9s} {'min s':>8s} {'load':>5s}"
    )
    groups: list[tuple[list[Case], int, int]] = []
    if not args.skip_paper:
        paper = [Case("paper", m, m, PAPER, 84, 128) for m in PAPER_METHODS]
        paper += [
            Case("paper-variants", label, "dcct", dataclasses.replace(PAPER, **o), 84, 128)
            for label, o in PAPER_VARIANTS
        ]
        groups.append((paper, paper_repeats, 1))
    cpu = [Case("cpu", m, m, CPU, 56, 64) for m in CPU_METHODS]
    cpu += [
        Case("cpu-candidates", label, "dcct", dataclasses.replace(PAPER, **o), 56, 64) for label, o in CPU_CANDIDATES
    ]
    groups.append((cpu, cpu_repeats, 2))
    rows = [row for cases, repeats, warmup in groups for row in measure_group(cases, repeats, warmup)]

    args.out.parent.mkdir(parents=True, exist_ok=True)
    result = {"command": " ".join([Path(sys.executable).name, *sys.argv]), "machine": machine(), "rows": rows}
    args.out.write_text(json.dumps(result, indent=1))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
