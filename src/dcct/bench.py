"""`dcct bench`: what one training step costs, per method, in one process on one machine.

For each method at a preset it times, as medians over repeats after a warm-up:
- `env_ms`: one env step with the method's views rendered (and the saliency map, where it has one);
- `update_ms`: one agent update (critic, then actor, alpha and targets on their schedule) on a
  batch sampled from the replay buffer, sampling included;
- `step_ms`: one full training step exactly as `dcct train` runs it (act, env step, store,
  sample, update), through the Trainer's own step function;
- `pretrain_ms`: one contrastive (CURL) iteration, for the methods that pretrain;
- `peak_mem_mb`: on CUDA the peak allocated memory (`torch.cuda.max_memory_allocated`); on CPU the
  peak resident memory above the process's level before the method was built (sampled every 5 ms).

Timings on CUDA are synchronised. The table gives each method's `step_ms` ratio to `ferm` measured
in the same run, beside the paper's ms/step and its ratio (Table 1).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import statistics
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from dcct.agents.strong_augment import parse_strong
from dcct.errors import DcctError
from dcct.files import write_text_whole
from dcct.methods import METHODS, get_pixel_method
from dcct.paper import paper_ms_per_step, paper_ratio_to_ferm
from dcct.train.config import TrainConfig, preset
from dcct.train.run_dir import device_name, resolve_device

if TYPE_CHECKING:
    from dcct.train.loop import Trainer

#: `--quick`: tiny networks and images, so the whole table takes seconds (for the test suite).
QUICK_OVERRIDES: dict[str, Any] = {
    "image_size": 48,
    "crop_size": 44,
    "sac.batch_size": 8,
    "sac.hidden_dim": 32,
    "curl.batch_size": 8,
    "encoder.transformer.embed_dim": 16,
    "encoder.tokenizer_filters": 8,
    "encoder.svea_vit.embed_dim": 16,
    "encoder.svea_vit.depth": 1,
    "encoder.svea_vit.num_heads": 2,
    "encoder.cnn_filters": 8,
    "replay_capacity": 500,
    "demo_episodes": 2,
}


@dataclass(frozen=True)
class BenchConfig:
    preset: str = "cpu"
    """The training preset whose sizes are timed: cpu or paper."""
    task: str = "reach"
    methods: tuple[str, ...] = tuple(METHODS)
    """Pixel methods to time (`METHODS`; the state oracle renders nothing); `ferm` is always added,
    as the reference of the ratios."""
    device: str = "auto"
    repeats: int = 20
    """Timed repetitions of each measurement (the median is reported)."""
    warmup: int = 5
    """Untimed repetitions first (allocator, cuDNN autotuning, lazy init)."""
    overrides: dict[str, Any] = field(default_factory=dict)
    """Config overrides for every method (e.g. {"sac.batch_size": 256})."""
    strong: str | None = None
    """Also time each of `methods` with this strong augmentation (`svea.strong`), as `<method>-aug`
    rows beside the plain ones: what the augmentation costs a training step."""
    variants: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Also time each of `methods` with each named set of further overrides, as `<method>-<name>` rows
    beside the plain ones (`--variant NAME='--field value ...'`): two recipes side by side in one run."""

    def __post_init__(self) -> None:
        for method in self.methods:
            get_pixel_method(method, "dcct bench")
        if self.strong is not None and not parse_strong(self.strong):
            raise DcctError("--strong none times nothing extra; name conv, overlay or a mix, or leave it out")
        for name in self.variants:
            if not name or not all(c.isalnum() or c in "-_" for c in name):
                raise DcctError(f"--variant name {name!r} must be letters, digits, - or _ (it names the rows)")
        if self.repeats < 1 or self.warmup < 0:
            raise DcctError(f"--repeats must be >= 1 and --warmup >= 0, got {self.repeats} and {self.warmup}")


@dataclass
class MethodTiming:
    method: str
    env_ms: float
    update_ms: float
    step_ms: float
    pretrain_ms: float | None
    peak_mem_mb: float
    ratio_to_ferm: float = float("nan")
    """step_ms / ferm's step_ms, both from this run."""
    paper_ms: float | None = None
    paper_ratio: float | None = None


class _PeakRSS:
    """Samples this process's resident memory in a thread; `peak_mb` is the peak above the start."""

    def __init__(self) -> None:
        self.start = self.peak = _rss_bytes()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._sample, daemon=True)
        self._thread.start()

    def _sample(self) -> None:
        while not self._stop.wait(0.005):
            self.peak = max(self.peak, _rss_bytes())

    def stop(self) -> float:
        self._stop.set()
        self._thread.join()
        return (max(self.peak, _rss_bytes()) - self.start) / 2**20


def _rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def device_sync(device: torch.device) -> None:
    """Wait for `device`'s queued work (CUDA); nothing to wait for on a CPU."""
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def _median_ms(fn: Callable[[], Any], repeats: int, warmup: int, device: torch.device, cycle: int = 1) -> float:
    """Median milliseconds of one call of `fn`, each sample the mean over `cycle` calls in a row.

    An update does different work on different calls (the actors and targets every
    `actor_update_every`-th), so a median over single calls can miss the expensive one altogether:
    timing whole cycles counts every part at its own frequency.
    """
    for _ in range(warmup * cycle):
        fn()
    device_sync(device)
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        for _ in range(cycle):
            fn()
        device_sync(device)
        times.append((time.perf_counter() - started) / cycle)
    return statistics.median(times) * 1000.0


def update_cycle(config: TrainConfig) -> int:
    """Updates after which an update's schedule repeats: the least common multiple of the actor's
    and the targets' periods (and CURL's, when it runs during RL). `dcct floor` counts one."""
    curl_every = config.curl.update_every if config.curl.during_rl else 1
    return math.lcm(config.sac.actor_update_every, config.sac.target_update_every, curl_every)


@contextlib.contextmanager
def filled_trainer(config: TrainConfig) -> Iterator[tuple[Trainer, Any]]:
    """A `Trainer` built as `dcct train` builds it, its demos recorded into its buffer as a run's are
    (they decide which rows a privileged critic's pixel actor trains on, so an update without them
    costs less than a run's), then `batch_size + 2` random decisions, and an env to step it with.
    For timing and profiling the update. A timed training step is one decision: `action_repeat` env
    steps, one update."""
    from dcct.train.build import make_trainer
    from dcct.train.progress import RunProgress

    random_steps = (config.sac.batch_size + 2) * config.action_repeat  # env steps, a multiple of the repeat
    config = config.with_overrides({"init_random_steps": random_steps, "eval_every": 0, "video_every": 0})
    with tempfile.TemporaryDirectory(prefix="dcct-bench-") as tmp:
        trainer = make_trainer(config, Path(tmp), quiet=True)
        with RunProgress(quiet=True) as progress:
            trainer.add_demos(progress)
        env = trainer.parts.make_train_env()
        try:
            trainer.start_episode(env)
            while trainer.step < config.init_random_steps:
                trainer.step_once(env)
            yield trainer, env
        finally:
            env.close()


def bench_method(config: TrainConfig, repeats: int, warmup: int) -> MethodTiming:
    """Time one method's env step, update, full training step and CURL iteration."""
    device = resolve_device(config.device)
    if device.type == "cuda":
        torch.cuda.reset_peak_memory_stats(device)
    rss = _PeakRSS()
    with filled_trainer(config) as (trainer, env):
        config = trainer.config
        rng = np.random.default_rng(0)

        def env_step() -> None:
            _, _, _, truncated, _ = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
            if truncated:
                env.reset(seed=1)

        def update() -> None:
            trainer.agent.update(trainer.buffer.sample(config.sac.batch_size), trainer.updates)
            trainer.updates += 1

        cycle = update_cycle(config) * config.update_every
        update_ms = _median_ms(update, repeats, warmup, device, update_cycle(config))
        step_ms = _median_ms(lambda: trainer.step_once(env), repeats, warmup, device, cycle)
        pretrain_ms = None
        if trainer.agent.curl is not None:
            curl, batch = trainer.agent.curl, config.curl.batch_size
            views = trainer.agent.views

            def curl_iteration() -> None:
                obs = trainer.buffer.sample_observations(batch, demos_only=False)
                curl.update({v: obs[v] for v in views}, ema=True)

            pretrain_ms = _median_ms(curl_iteration, repeats, warmup, device)
        env.reset(seed=1)
        env_ms = _median_ms(env_step, repeats, warmup, device)
    peak = torch.cuda.max_memory_allocated(device) / 2**20 if device.type == "cuda" else rss.stop()
    if device.type == "cuda":
        rss.stop()
    return MethodTiming(config.method, env_ms, update_ms, step_ms, pretrain_ms, peak)


def run_bench(bench: BenchConfig, echo: Callable[[str], None] = print) -> dict[str, Any]:
    """Time every method of `bench`; returns the JSON-ready results (machine, config, rows)."""
    runs: list[tuple[str, str, dict[str, Any]]] = [(m, m, {}) for m in dict.fromkeys(["ferm", *bench.methods])]
    if bench.strong is not None:
        runs += [(f"{m}-aug", m, {"svea.strong": bench.strong}) for m in bench.methods]
    for name, changes in bench.variants.items():
        runs += [(f"{m}-{name}", m, changes) for m in bench.methods]
    timings: dict[str, MethodTiming] = {}
    for label, method, strong in runs:
        overrides = {**bench.overrides, **strong, "device": bench.device}
        config = preset(bench.preset, bench.task, method).with_overrides(overrides)
        echo(f"timing {label} ...")
        timings[label] = bench_method(config, bench.repeats, bench.warmup)
        timings[label].method = label
    ferm = timings["ferm"].step_ms
    for t in timings.values():
        t.ratio_to_ferm = t.step_ms / ferm
        t.paper_ms, t.paper_ratio = paper_ms_per_step(t.method), paper_ratio_to_ferm(t.method)
    return {
        "preset": bench.preset,
        "task": bench.task,
        "device": device_name(resolve_device(bench.device)),
        "repeats": bench.repeats,
        "warmup": bench.warmup,
        "overrides": bench.overrides,
        "strong": bench.strong,
        "variants": bench.variants,
        "torch": torch.__version__,
        "threads": torch.get_num_threads(),
        "rows": [asdict(t) for t in timings.values()],
    }


def format_table(results: dict[str, Any]) -> str:
    """The results as a Markdown table."""

    def num(x: float | None, digits: int = 1) -> str:
        return "–" if x is None else f"{x:.{digits}f}"

    lines = [
        f"`dcct bench`, preset {results['preset']}, {results['task']}, on {results['device']} "
        f"(torch {results['torch']}, {results['threads']} threads); medians of {results['repeats']} after "
        f"{results['warmup']} warm-up",
        "",
        "| method | env step (ms) | update (ms) | training step (ms) | ratio to ferm | paper ms/step | paper ratio "
        "| CURL iteration (ms) | peak memory (MB) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results["rows"]:
        lines.append(
            f"| {r['method']} | {num(r['env_ms'])} | {num(r['update_ms'])} | {num(r['step_ms'])} | "
            f"{num(r['ratio_to_ferm'], 2)} | {num(r['paper_ms'])} | {num(r['paper_ratio'], 2)} | "
            f"{num(r['pretrain_ms'])} | {num(r['peak_mem_mb'], 0)} |"
        )
    return "\n".join(lines)


def write_results(results: dict[str, Any], path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_whole(path, json.dumps(results, indent=2) + "\n")


def parse_methods(text: str | None, tool: str = "dcct bench") -> tuple[str, ...]:
    """A --methods list of pixel methods (all of `METHODS` when empty); `tool` names the command in errors."""
    if not text:
        return tuple(METHODS)
    methods: Sequence[str] = [m.strip() for m in text.split(",") if m.strip()]
    for m in methods:
        get_pixel_method(m, tool)
    return tuple(methods)
