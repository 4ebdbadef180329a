"""`dcct train`: demos, contrastive pretraining, then online SAC/SVEA with evaluation and checkpoints.

One env step at a time, like FERM: act, step, store, update. Checkpoints hold everything that a
run's future depends on (networks, optimisers, replay with demos, env state mid-episode, RNG
states, counters and timers), so a resumed run continues exactly as the uninterrupted one would
on the same machine. Ctrl-C (SIGINT) and SIGTERM save a checkpoint at the next step boundary and
exit cleanly; a second Ctrl-C stops at once. `stop_at` pauses a run the same way at a given step, its
schedule (`steps`) unchanged, so that part of a long run can be compared with another's.
"""

from __future__ import annotations

import functools
import json
import sys
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from dcct.data.batch import Batch
from dcct.envs.tasks import EPISODE_STEPS
from dcct.envs.threaded import ThreadedEnv
from dcct.errors import DcctError
from dcct.train.checkpoint import capture_rng_state, load_latest, previous_path, restore_rng_state, save_checkpoint
from dcct.train.checkpoint_content import saved_config, training_state_check
from dcct.train.demo_phases import run_demo_phase
from dcct.train.evaluate import evaluate
from dcct.train.guard import DivergenceGuard, OverestimationWatch, TrainingDiverged, float_tensors
from dcct.train.levers.base import DemoPhase
from dcct.train.parts import RunParts
from dcct.train.progress import RunProgress
from dcct.train.run_dir import (
    CHECKPOINT_FILE,
    EVAL_FIELDS,
    TRAIN_FIELDS,
    check_resume_steps,
    checkpoint_config_differences,
    clear_logs,
    device_name,
)
from dcct.train.run_logs import RunLogger
from dcct.train.run_store import RunStore
from dcct.train.seeds import train_episode_seed
from dcct.train.stop import StopRequested
from dcct.train.storage import check_free_space, check_writable
from dcct.train.summary import write_summary
from dcct.train.video import write_episode_video
from dcct.train.wiring import RunEnv


class Trainer:
    """One run: demos, pretraining, then the online loop, on the parts `dcct.train.build.build_run`
    made (`dcct.train.build.make_trainer` builds them from a config)."""

    def __init__(self, parts: RunParts, run_dir: Path, quiet: bool = False, store: RunStore | None = None):
        self.parts = parts
        self.store = store  # the run's durable copy (--storage): updated at every checkpoint
        self.config = parts.config
        self.spec = parts.method
        self.agent = parts.agent
        self.buffer = parts.buffer
        self.device = parts.device
        self.run_dir = run_dir
        self.quiet = quiet
        self.stop = StopRequested()
        self.action_dim = parts.agent.action_dim
        streams = parts.streams
        self.explore_rng, self.curriculum_rng, self.hindsight_rng = (
            streams.explore,
            streams.curriculum,
            streams.hindsight,
        )
        self.augment_rng = streams.augment
        self.hooks = parts.hooks  # what the levers do in the loop (`dcct.train.levers`)
        self.guard, self.overestimation = DivergenceGuard(self.agent), OverestimationWatch()
        # Counters and timers: all in the checkpoint.
        self.step = 0
        self.episode = 0
        self.updates = 0
        self.phase = "demos"
        self.timers = {"train_s": 0.0, "pretrain_s": 0.0, "eval_s": 0.0, "wall_s": 0.0}
        self.pretrain_losses: list[float] = []
        self.window: dict[str, list[float]] = defaultdict(list)
        self.last_episode = {"episode_return": float("nan"), "episode_success": float("nan")}
        self.episode_return = 0.0
        # The step of the last checkpoint written (None: none yet), and whether the file at
        # checkpoint.pt is whole (False after a resume fell back to checkpoint.prev.pt).
        self.saved_step: int | None = None
        self.saved_path = run_dir / CHECKPOINT_FILE
        self.latest_whole = True
        self.obs: dict[str, np.ndarray] | None = None
        self._wall_origin = time.perf_counter()

    @property
    def train_fields(self) -> tuple[str, ...]:
        """The columns of train.csv: every run's, then its wiring's own."""
        return TRAIN_FIELDS + self.parts.wiring.train_fields

    @property
    def renders(self) -> bool:
        """Whether evaluation episodes can be saved as videos (the state oracle renders nothing)."""
        return self.parts.wiring.renders

    # ------------------------------------------------------------------ setup

    def add_demos(self, progress: RunProgress) -> None:
        """Record (or load) the run's demos into its buffer and fit the agent to them (a run's first
        phase; public for `dcct bench`, whose updates should see the rows a run's do)."""
        cfg = self.config
        if cfg.demo_episodes == 0 and cfg.demos is None:
            return
        progress.phase("demos", cfg.demo_episodes)
        demos = self.parts.wiring.demos(self.run_dir)
        self.buffer.add_demos(demos)
        self.parts.wiring.fit_to_demos(self.agent, demos)
        progress.advance(cfg.demo_episodes)

    def _curl_phase(self) -> DemoPhase | None:
        """The method's contrastive pretraining on the demos (None for the methods that do not pretrain)."""
        iterations = self.config.curl.iterations if self.spec.pretrain else 0
        if iterations == 0:
            return None
        curl = self.agent.curl
        assert curl is not None, "make_agent gives every method that pretrains a CURL module"
        batch_size = self.config.curl.batch_size

        def demo_views() -> dict[str, Any]:  # the agent's views only: the buffer may hold a critic's state too
            obs = self.buffer.sample_observations(batch_size, demos_only=True)
            return {v: obs[v] for v in self.agent.views}

        steps = functools.partial(curl.pretrain, demo_views)
        return DemoPhase("pretraining", "pretrain.csv", iterations, steps, "curl_loss", "iterations", "CURL loss")

    def _run_demo_phases(self, progress: RunProgress) -> None:
        """CURL's pretraining, then each lever's phase on the demos (BC pretraining, IBRL's BC actor)."""
        curl = self._curl_phase()
        for phase in ([curl] if curl is not None else []) + list(self.hooks.demo_phases()):
            started = time.perf_counter()
            try:
                losses = run_demo_phase(phase, progress, self.stop, self.run_dir)
            except TrainingDiverged as exc:
                raise self._diverged(exc) from None
            finally:
                self.timers["pretrain_s"] += time.perf_counter() - started
            if phase is curl:
                self.pretrain_losses = losses

    # ------------------------------------------------------------------ checkpoints

    def state_dict(self, env: RunEnv) -> dict[str, Any]:
        return {
            "config": json.dumps(self.config.to_dict()),
            "counters": {
                "step": self.step,
                "episode": self.episode,
                "updates": self.updates,
                "episode_return": self.episode_return,
            },
            "phase": self.phase,
            "timers": dict(self.timers),
            "pretrain_losses": list(self.pretrain_losses),
            "window": {k: list(v) for k, v in self.window.items()},
            "last_episode": dict(self.last_episode),
            "agent": self.agent.state_dict(),
            "buffer": self.buffer.state_dict(),
            "env": env.get_state(),
            "rng": capture_rng_state(),
            "explore_rng": self.explore_rng.bit_generator.state,
            "curriculum_rng": self.curriculum_rng.bit_generator.state,
            "augment_rng": self.augment_rng.get_state(),
            "hindsight_rng": self.hindsight_rng.bit_generator.state,
        }

    def load_state_dict(self, state: dict[str, Any], env: RunEnv, path: Path | None = None) -> None:
        path = path or self.run_dir / CHECKPOINT_FILE
        diff = checkpoint_config_differences(saved_config(state, path), self.config)
        if diff:
            raise DcctError(
                f"checkpoint {path} was made with another config (differs in {', '.join(diff)}); "
                "resume it with its own config.json, or start a new run"
            )
        c = state["counters"]
        self.step, self.episode, self.updates = c["step"], c["episode"], c["updates"]
        self.episode_return = c["episode_return"]
        self.phase = state["phase"]
        self.timers = dict(state["timers"])
        self.pretrain_losses = list(state["pretrain_losses"])
        self.window = defaultdict(list, {k: list(v) for k, v in state["window"].items()})
        self.last_episode = dict(state["last_episode"])
        self.agent.load_state_dict(state["agent"])
        self.buffer.load_state_dict(state["buffer"])
        self.obs = env.set_state(state["env"])
        restore_rng_state(state["rng"])
        self.explore_rng.bit_generator.state = state["explore_rng"]
        self.curriculum_rng.bit_generator.state = state["curriculum_rng"]
        self.augment_rng.set_state(state["augment_rng"].cpu())
        if "hindsight_rng" in state:  # checkpoints before `hindsight_strategy` never drew from it
            self.hindsight_rng.bit_generator.state = state["hindsight_rng"]

    def save(self, env: RunEnv) -> None:
        """Write a checkpoint, after checking that the state is finite: a poisoned state is never saved."""
        self._check_state()
        self.timers["wall_s"] = self._wall()
        save_checkpoint(self.run_dir / CHECKPOINT_FILE, self.state_dict(env), keep_previous=self.latest_whole)
        self.saved_step, self.saved_path, self.latest_whole = self.step, self.run_dir / CHECKPOINT_FILE, True
        if self.store is not None:
            try:
                self.store.push(self.run_dir)
            except DcctError as exc:  # the local checkpoint is whole; the next one tries the copy again
                print(f"warning: {exc}; training goes on, and the next checkpoint copies again", file=sys.stderr)

    def _diverged(self, exc: TrainingDiverged) -> TrainingDiverged:
        """`exc` with where the run can go on from."""
        if self.saved_step is None:
            return TrainingDiverged(
                f"{exc}; no checkpoint was written yet, so `dcct train --resume {self.run_dir}` starts the run over"
            )
        return TrainingDiverged(
            f"{exc}; the last good checkpoint is {self.saved_path} (step {self.saved_step}), "
            f"`dcct train --resume {self.run_dir}` continues from it"
        )

    def _check_state(self) -> None:
        try:
            self.guard.check_state(f"by step {self.step} (update {self.updates})")
        except TrainingDiverged as exc:
            raise self._diverged(exc) from None

    def checkpoint_bytes_estimate(self) -> int:
        """About how big this run's last checkpoint will be: the replay frames it will hold, plus the
        networks with their targets and Adam moments (three times the weights)."""
        cfg = self.config
        per_slot = self.buffer.bytes_per_slot
        decisions, per_episode = cfg.steps // cfg.action_repeat, EPISODE_STEPS // cfg.action_repeat
        episodes = decisions // per_episode
        frames = decisions + episodes + 1
        frames += self.hooks.extra_frames(episodes, per_episode)
        online = min(cfg.replay_capacity, frames)
        demos = cfg.demo_episodes * (per_episode + 1)
        weights = sum(t.numel() * t.element_size() for t in float_tensors(self.agent.state_dict()))
        return (online + demos) * per_slot + 3 * weights

    def check_storage(self) -> None:
        """Fail before training when the run directory is read-only, full, or too small for the checkpoints."""
        check_writable(self.run_dir)
        checkpoint = self.run_dir / CHECKPOINT_FILE
        check_free_space(self.run_dir, self.checkpoint_bytes_estimate(), [checkpoint, previous_path(checkpoint)])

    # ------------------------------------------------------------------ the run

    def run(self, resume: bool = False, stop_at: int | None = None) -> dict[str, Any]:
        """Train from the start, or from the last checkpoint with `resume`; with `stop_at`, pause at
        that env step with a checkpoint (a later `resume` goes on to `steps`)."""
        cfg = self.config
        checkpoint = self.run_dir / CHECKPOINT_FILE
        state: dict[str, Any] | None = None
        if resume and (checkpoint.exists() or previous_path(checkpoint).exists()):
            # a refused or damaged file fails before any env is built
            state, source = load_latest(checkpoint, check=training_state_check(self.buffer.check_state))
            check_resume_steps(self.run_dir, cfg, state, source)
        env = self.parts.make_train_env()
        eval_env = self.parts.make_eval_env()
        logger: RunLogger | None = None
        try:
            resume_step = None
            if state is not None:
                self.load_state_dict(state, env, source)
                del state
                resume_step = self.saved_step = self.step
                self.saved_path, self.latest_whole = source, source == checkpoint
            elif resume:  # stopped before its first checkpoint: nothing to resume, start over
                clear_logs(self.run_dir)
            self._wall_origin = time.perf_counter() - self.timers["wall_s"]
            logger = RunLogger(self.run_dir, EVAL_FIELDS[1:], self.train_fields[1:], resume_step=resume_step)
            with self.stop.installed(), RunProgress(self.quiet) as progress:
                if resume_step is not None:
                    progress.log(f"resumed {self.run_dir} at step {self.step}")
                else:
                    progress.log(f"{cfg.method} on {cfg.task}, preset {cfg.preset}, device {device_name(self.device)}")
                    self.add_demos(progress)
                    self._run_demo_phases(progress)
                    self.phase = "train"
                    self.start_episode(env)
                    self._maybe_evaluate(eval_env, logger, progress, force=True)
                    self.save(env)
                self._train(env, eval_env, logger, progress, cfg.steps if stop_at is None else stop_at)
        finally:
            if logger is not None:
                logger.close()
            env.close()
            eval_env.close()
        summary = self.summary()
        if self.store is not None:
            self.store.push(self.run_dir)  # now with summary.json; a failure here is the run's error
        return summary

    def _train(self, env: RunEnv, eval_env: RunEnv, logger: RunLogger, progress: RunProgress, stop_at: int) -> None:
        cfg = self.config
        progress.phase("training", cfg.steps, completed=self.step)
        window_started, window_steps = time.perf_counter(), 0
        while self.step < min(cfg.steps, stop_at):
            if self.stop.flag:
                self.save(env)
                progress.log(f"stopped at step {self.step}; checkpoint saved, resume with --resume {self.run_dir}")
                raise KeyboardInterrupt
            started = time.perf_counter()
            self.step_once(env)
            self.timers["train_s"] += time.perf_counter() - started
            window_steps += 1

            if self.step % cfg.log_every == 0:
                self._check_state()
                elapsed = time.perf_counter() - window_started
                sps = window_steps / elapsed if elapsed > 0 else 0.0
                self._log_train(logger, sps, progress)
                progress.advance(self.step, sps)
                window_started, window_steps = time.perf_counter(), 0
            evaluated = self._maybe_evaluate(eval_env, logger, progress)
            if self.step % cfg.checkpoint_every == 0 or self.step == cfg.steps:
                self.save(env)
            if evaluated:  # evaluation and checkpoint time are not steps/s
                window_started, window_steps = time.perf_counter(), 0
        progress.advance(self.step)
        if self.step < cfg.steps:
            if self.saved_step != self.step:
                self.save(env)
            progress.log(
                f"paused at step {self.step} (--stop-at); checkpoint saved, resume with --resume {self.run_dir}"
            )

    def step_once(self, env: RunEnv) -> None:
        """One training step, as the loop takes it: act (randomly during `init_random_steps`), step
        `env` (`action_repeat` env steps), store the transition, update on schedule, and reset at the
        episode's end. Public for `dcct bench`, which times it."""
        cfg = self.config
        assert self.obs is not None
        if self.step < cfg.init_random_steps:
            warmup = self.hooks.warmup_action(self.obs)  # IBRL's: its BC actor's, with noise
            action = (
                self.explore_rng.uniform(-1.0, 1.0, self.action_dim).astype(np.float32) if warmup is None else warmup
            )
        else:
            action = self.agent.act(self.obs, eval_mode=False)
        repeat = cfg.action_repeat  # env steps per decision: every counter below is in env steps
        updates = self.step + repeat >= cfg.init_random_steps and (self.step // repeat + 1) % cfg.update_every == 0
        if updates and isinstance(env, ThreadedEnv):
            env.step_async(action)  # the env steps in its thread while this one updates
            self._update()
            next_obs, reward, terminated, truncated, info = env.step_wait()
            self.buffer.add(self.obs, action, reward, next_obs, terminated, truncated)
        else:
            next_obs, reward, terminated, truncated, info = env.step(action)
            self.buffer.add(self.obs, action, reward, next_obs, terminated, truncated)
            if updates:
                self._update()
        self.step += repeat
        self.episode_return += reward
        if terminated or truncated:
            self.last_episode = {"episode_return": self.episode_return, "episode_success": float(info["is_success"])}
            self.hooks.episode_ended(env, self.buffer)
            self.episode += 1
            self.episode_return = 0.0
            self.start_episode(env)
        else:
            self.obs = next_obs

    def _reset_train_env(self, env: RunEnv) -> dict[str, np.ndarray]:
        options = self.hooks.reset_options(self.step)  # the curriculum's expert starts
        obs, _ = env.reset(seed=train_episode_seed(self.config.seed, self.episode), options=options)
        return obs

    def update_agent(self, batch: Batch) -> dict[str, float]:
        """One agent update on `batch`, counted; its metrics. Public for `dcct floor`, which counts its FLOPs."""
        metrics = self.agent.update(batch, self.updates)
        self.updates += 1
        return metrics

    def start_episode(self, env: RunEnv) -> None:
        """Reset `env` for the next training episode (the curriculum may start it from an expert state)."""
        self.obs = self._reset_train_env(env)

    def _update(self) -> None:
        for _ in range(self.config.updates_per_step):
            metrics = self.update_agent(self.buffer.sample(self.config.sac.batch_size))
            try:
                self.guard.check_metrics(metrics, f"at step {self.step + 1} (update {self.updates})")
            except TrainingDiverged as exc:
                raise self._diverged(exc) from None
            for name, value in metrics.items():
                self.window[name].append(value)

    def _log_train(self, logger: RunLogger, sps: float, progress: RunProgress) -> None:
        row: dict[str, float] = {k: float(np.mean(v)) for k, v in self.window.items() if k in self.train_fields and v}
        if (warning := self.overestimation.check(row.get("q1"), self.step)) is not None:
            progress.log(warning)
        row.update(self.last_episode, updates=self.updates, steps_per_s=sps, wall_s=self._wall())
        logger.log_train(self.step, row)
        self.window.clear()

    def _maybe_evaluate(self, eval_env: RunEnv, logger: RunLogger, progress: RunProgress, force: bool = False) -> bool:
        cfg = self.config
        due = cfg.eval_every > 0 and (force or self.step % cfg.eval_every == 0 or self.step == cfg.steps)
        if not due:
            return False
        started = time.perf_counter()
        video_due = (
            self.renders and cfg.video_every > 0 and (self.step % cfg.video_every == 0 or self.step == cfg.steps)
        )
        result = evaluate(self.agent, eval_env, cfg.eval_episodes, record_first=video_due, seed_base=cfg.eval_seed_base)
        if video_due:
            write_episode_video(self.run_dir / "videos" / f"eval_{self.step:07d}.mp4", result.frames)
        self.timers["eval_s"] += time.perf_counter() - started
        logger.log_eval(
            self.step,
            {
                "success_last": result.success_last,
                "success_any": result.success_any,
                "mean_return": result.mean_return,
                "train_s": self.timers["train_s"],
                "wall_s": self._wall(),
            },
        )
        progress.evaluated(self.step, result.success_last, result.success_any, result.mean_return)
        return True

    def _wall(self) -> float:
        """Wall-clock seconds of this run so far, across resumes (time between sessions excluded)."""
        return time.perf_counter() - self._wall_origin

    # ------------------------------------------------------------------ results

    def summary(self) -> dict[str, Any]:
        """Table 1's metrics for this run (docs/metrics.md), written to summary.json."""
        return write_summary(self.run_dir, self.config, self.step, self.timers, len(self.pretrain_losses), self.device)
