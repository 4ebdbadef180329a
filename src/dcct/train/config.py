"""The training configuration: one typed dataclass tree, two presets, file and CLI overrides.

Precedence: the preset's values, then a config file (`--config FILE.json`), then command-line
overrides (`--eval-every 500`, `--sac.batch-size 64`, `--encoder.transformer.embed-dim 32`).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import re
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dcct.agents.curl import CurlConfig
from dcct.agents.sac_config import SACConfig
from dcct.agents.svea import SVEAConfig
from dcct.envs.tasks import get_task
from dcct.errors import DcctError
from dcct.files import write_text_whole
from dcct.limits import check_seed
from dcct.methods import METHODS, ORACLES, MethodSpec, get_method
from dcct.models.config import CPU, PAPER, EncoderConfig
from dcct.registry import DEVICES, PRESETS
from dcct.train.config_check import check_config_tree, read_json
from dcct.train.config_rules import check_counts, check_image_sizes, check_state_method_fields
from dcct.train.levers import LeverSections, check_levers, lever_labels
from dcct.train.levers.base import RunFacts
from dcct.train.levers.base import flag as _flag
from dcct.train.levers.expert_reset import ExpertResetConfig
from dcct.train.levers.her import HERConfig


@dataclass(frozen=True)
class TrainConfig(LeverSections):
    """Everything one `dcct train` run needs. Frozen: derive variants with `with_overrides`."""

    task: str = "reach"
    """Fetch task: reach, push or pick_and_place."""
    method: str = "dcct"
    """Method or ablation name (see `dcct.methods.METHODS`)."""
    preset: str = "paper"
    """The preset these values started from: `paper` (faithful) or `cpu` (sized for a 2-core CPU)."""
    seed: int = 0
    """Seeds torch, numpy and the training episodes. Evaluation episodes and demos do not depend on it."""
    device: str = "auto"
    """auto (CUDA when available), cpu or cuda."""

    steps: int = 100_000
    """Online environment steps (demos and pretraining not counted)."""
    init_random_steps: int = 1000
    """Steps of uniformly random actions at the start, before any update (FERM: 1000)."""
    update_every: int = 1
    """One agent update every this many env steps (1: one update per step, as FERM)."""
    action_repeat: int = 1
    """Fetch steps each chosen action is held for (DrQ-v2 and VRL3: 2). The agent decides, sees a frame,
    stores a transition and updates once per decision, so a repeat of k costs about 1/k per env step and
    shortens the horizon the critic bootstraps over to 50/k decisions. Every step count (steps,
    init_random_steps, eval_every, ...) stays in env steps and must be a multiple of k. A decision's
    reward is the last Fetch step's -1/0, so episode returns sum over decisions. 1: off (the paper)."""
    updates_per_step: int = 1
    """Agent updates, each on a fresh batch, at every step that updates: the update-to-data ratio is
    updates_per_step / update_every. RLPD (Ball et al. 2023) raises it to 20 on state inputs."""
    image_size: int = 100
    """Rendered image size in pixels (FERM: 100)."""
    crop_size: int = 84
    """Size of the random crop in training and the centre crop when acting (FERM: 84)."""
    saliency: str = "spectral_residual"
    """Saliency method of the saliency view: spectral_residual, fine_grained or none."""
    goal_marker: str = "fetch"
    """How every render draws the goal (training, evaluation, demos, relabelled copies): `fetch`,
    Fetch's 2 cm opaque sphere, which the block hides when the goal is its centre; `visible`, a 4 cm
    half-opaque sphere the block cannot hide. `visible` changes the environment's look: results name
    it (`dcct.envs.goal_marker`). Pixel methods only; both presets keep `fetch`."""
    multisample: int = 4
    """Samples per pixel of the renderer's anti-aliasing, in every render (training, evaluation, demos,
    relabelled copies): Fetch's own 4. 0 turns it off: Push's two 64 px views render in about 40% of
    the time on Mesa's software renderer, and the pixels at edges change, so results name it
    (`-ms0`; docs/performance.md). Pixel methods only; both presets keep 4."""

    demo_episodes: int = 10
    """Successful expert demonstrations put in the replay buffer (the paper: 10)."""
    demos: str | None = None
    """Path of a demo file to load; None records them into the run directory."""
    replay_capacity: int = 100_000
    """Online replay slots (one frame each); the demos are held apart and never evicted."""
    demo_fraction: float | None = None
    """Fraction of each batch drawn from the demos; None samples uniformly over all transitions."""
    nstep: int = 1
    """Rewards summed per sampled transition before bootstrapping (1: one-step SAC, as FERM; DrQ-v2: 3)."""
    actor_own_head: bool | None = None
    """How the actor reads the pixels. True: its own Linear -> LayerNorm head over the critic's detached
    trunk, as FERM's and SVEA's code (every pixel method's wiring, `MethodSpec.actor_own_head`). False:
    the critic encoder's whole output, detached, as DrQ-v2. Both presets set the method's own; None
    (outside a preset) means the same. A saved config without it is read with the wiring it was
    trained with (`WIRING_BEFORE_SWITCH`)."""
    state_normalize: bool = True
    """state-sac only: feed the networks (state - mean) / std, with the mean and std of the demos' states
    (std floored at 0.01, result clipped to +-5), as HER's and Zoo's Fetch recipes normalise
    observations. Raw Fetch positions sit near (1.3, 0.7, 0.5) m and differ by centimetres, which an
    MLP barely tells apart: without it, a run's policy was the same action in every state."""

    threads: int = 1
    """torch intra-op threads of this run (execution only). 1 by default: on a 2-core machine two
    threads alone are faster, but beside one other run they collapse, while two one-thread runs side
    by side each keep their speed (docs/performance.md, "Threads"). Use 2 for a run alone."""
    overlap_env: bool = False
    """Step the env (physics, rendering, saliency) in a worker thread while the update runs. Each update
    then samples the buffer without the transition being stepped (a one-step lag), so it is off by
    default to keep FERM's loop; docs/performance.md measures the gain."""

    eval_every: int = 1000
    """Evaluate every this many env steps (and at step 0, after pretraining); 0 disables."""
    eval_episodes: int = 20
    """Episodes per evaluation, deterministic action on the centre crop, fixed seeds."""
    eval_seed_base: int = 2_000_000_000
    """Evaluation episode i resets with seed eval_seed_base + i. Keep the default for every reported
    result. A probe that tunes the recipe evaluates on other episodes (the validation seeds,
    2_500_000_000), so tuning never sees the reported ones."""
    video_every: int = 5000
    """Save an MP4 of the first evaluation episode every this many steps (and at the end); 0: never."""
    log_every: int = 100
    """Write a train.csv row (metrics averaged over the window) every this many env steps."""
    checkpoint_every: int = 2000
    """Save a checkpoint every this many env steps (and at the end and on Ctrl-C)."""

    encoder: EncoderConfig = field(default_factory=lambda: PAPER)
    """The encoder's hyperparameters (each encoder kind reads the fields it needs)."""
    sac: SACConfig = field(default_factory=SACConfig)
    """SAC's hyperparameters (FERM's recipe)."""
    curl: CurlConfig = field(default_factory=CurlConfig)
    """Contrastive pretraining, for the methods that pretrain."""

    def __post_init__(self) -> None:
        get_task(self.task)
        spec = get_method(self.method)  # the one lookup of the name; an unknown method fails here
        object.__setattr__(self, "_spec", spec)  # frozen, and no field: the saved config keeps the name
        check_seed(self.seed, _flag("seed"))
        check_seed(self.eval_seed_base + self.eval_episodes - 1, f"{_flag('eval_seed_base')} + eval_episodes - 1")
        from dcct.envs.saliency import make_saliency  # an unknown --saliency fails before anything is written

        make_saliency(self.saliency)
        if self.preset not in PRESETS:
            raise DcctError(f"unknown preset {self.preset!r}; choose from " + ", ".join(PRESETS))
        if self.device not in DEVICES:
            raise DcctError(f"unknown device {self.device!r}; choose from " + ", ".join(DEVICES))
        check_counts(self)
        check_image_sizes(self.image_size, self.crop_size)
        check_levers(self, self.facts)
        check_state_method_fields(self)
        if self.demo_episodes == 0 and self.demos is None and spec.pretrain:
            raise DcctError(f"method {self.method} pretrains on demos; set {_flag('demo_episodes')} to 1 or more")

    @property
    def facts(self) -> RunFacts:
        """What the levers' checks and labels read of the rest of the config."""
        return RunFacts(
            method=self.spec,
            privileged_critic=self.privileged.critic,
            has_demos=self.demo_episodes > 0 or self.demos is not None,
            saliency=self.saliency,
            default_demo_fraction=CPU_DEMO_FRACTION if self.preset == "cpu" else None,
        )

    @property
    def spec(self) -> MethodSpec:
        """What the method is made of (`dcct.methods`), looked up once, when the config was made."""
        spec: MethodSpec = self.__dict__["_spec"]
        return spec

    @property
    def results_name(self) -> str:
        """How results name a run of this config: the method, then each lever's label in the
        registry's order (`dcct-asym-demo8-ms0`; `dcct.train.levers.LEVERS`)."""
        return self.method + lever_labels(self, self.facts)

    @property
    def views(self) -> tuple[str, ...]:
        return self.spec.views

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def with_overrides(self, overrides: dict[str, Any]) -> TrainConfig:
        """A copy with dotted-name overrides applied, e.g. {"sac.batch_size": 64, "steps": 500}."""
        changed: TrainConfig = _replace(self, {field_name(k): v for k, v in overrides.items()})
        return changed


#: The cpu recipe's share of each batch drawn from the demos (RLPD, SERL).
CPU_DEMO_FRACTION = 0.5
#: The paper preset's online steps per task: at least 1.2x the largest step count Table 1 reports
#: for the task (Reach 19K, Pick-and-Place 83K, Push 203K).
PAPER_STEPS = {"reach": 25_000, "pick_and_place": 100_000, "push": 250_000}
#: The cpu recipe's online steps per task, the same for every method (docs/decisions.md).
CPU_STEPS = {"reach": 10_000, "pick_and_place": 30_000, "push": 40_000}


def _methods_own(method: str) -> dict[str, Any]:
    """What a preset writes out for the method, so that a saved config keeps it: its `actor_own_head`
    and its strong augmentation (None for the oracle, which has no image encoder)."""
    spec = METHODS.get(method)
    if spec is None:
        return {"actor_own_head": None, "svea": SVEAConfig()}
    return {"actor_own_head": spec.actor_own_head, "svea": SVEAConfig(strong="conv" if spec.rl == "svea" else "none")}


def preset(name: str, task: str = "reach", method: str = "dcct") -> TrainConfig:
    """The named preset for a task and method."""
    task_name, own = get_task(task).name, _methods_own(method)
    if name == "paper":
        return TrainConfig(task=task, method=method, preset="paper", steps=PAPER_STEPS[task_name], **own)
    if name == "cpu":
        # Sized by measurement on a 2-core CPU (docs/training.md): 64 px renders, 56 px crops,
        # batch 64, the cheap lite ViT shape, 1000 CURL iterations. Then the sample-efficiency
        # levers, identical for every method (docs/decisions.md, "The cpu recipe"): half of each
        # batch from the demos (RLPD, SERL), 3-step returns (DrQ-v2), Q-filtered BC on the demo rows
        # at TD3+BC's weight 1/2.5, and half of the early episodes started from expert states.
        return TrainConfig(
            task=task,
            method=method,
            preset="cpu",
            steps=CPU_STEPS[task_name],
            image_size=64,
            crop_size=56,
            replay_capacity=50_000,
            eval_every=1000,
            eval_episodes=20,
            video_every=5000,
            demo_fraction=CPU_DEMO_FRACTION,
            nstep=3,
            expert_reset=ExpertResetConfig(share=0.5, until=0.5),
            encoder=CPU,
            sac=SACConfig(batch_size=64, bc_weight=0.4),
            curl=CurlConfig(iterations=1000, batch_size=64),
            # The state oracle alone may relabel goals (HER, SB3/Zoo's n_sampled_goal 4): docs/training.md.
            her=HERConfig(ratio=0.8 if method in ORACLES else 0.0),
            **own,
        )
    raise DcctError(f"unknown preset {name!r}; choose from " + ", ".join(PRESETS))


# ------------------------------------------------------------------ overrides


def _joined(name: str) -> str:
    return re.sub(r"[._-]", "-", name)


@functools.cache
def _names_by_spelling() -> dict[str, str]:
    leaves = list(all_fields())
    sections = {leaf.rsplit(".", 1)[0] for leaf in leaves if "." in leaf}
    names = {_joined(name): name for name in [*leaves, *sections]}
    assert len(names) == len(leaves) + len(sections), "two config fields are spelled alike"
    return names


def field_name(name: str) -> str:
    """The dotted name of the field that `name` spells: the parts of a name may be joined by '.',
    '-' or '_' alike, so that `privileged_critic`, `--privileged-critic` and `privileged.critic`
    are one field. A name that spells no field comes back as it is, for its user to name."""
    return _names_by_spelling().get(_joined(name), name)


def by_field_names(data: dict[str, Any]) -> dict[str, Any]:
    """A config tree from a file, checked (`check_config_tree`), with each value at the place of the
    field its name spells (`field_name`): a flat `{"her_ratio": 0.8}` is `{"her": {"ratio": 0.8}}`."""
    tree: dict[str, Any] = {}
    for dotted, value in leaves(check_config_tree(data, TrainConfig)).items():
        *path, leaf = field_name(dotted).split(".")
        target = tree
        for part in path:
            target = target.setdefault(part, {})
            if not isinstance(target, dict):
                raise DcctError(f"config field {'.'.join(path)!r} is given both as a value and as a section")
        target[leaf] = value
    return check_config_tree(tree, TrainConfig)


def leaves(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """A nested config dict's leaves by dotted name."""
    out: dict[str, Any] = {}
    for key, value in tree.items():
        if isinstance(value, Mapping):
            out.update(leaves(value, f"{prefix}{key}."))
        else:
            out[prefix + key] = value
    return out


def field_types(cls: type) -> dict[str, Any]:
    """Field name -> resolved type of a dataclass."""
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls)}


def _is_dataclass_type(tp: Any) -> bool:
    return isinstance(tp, type) and dataclasses.is_dataclass(tp)


def all_fields(cls: type = TrainConfig, prefix: str = "") -> dict[str, Any]:
    """Every leaf field of the tree, by dotted name, with its type."""
    out: dict[str, Any] = {}
    for name, tp in field_types(cls).items():
        if _is_dataclass_type(tp):
            out.update(all_fields(tp, f"{prefix}{name}."))
        else:
            out[prefix + name] = tp
    return out


def _replace(config: Any, overrides: dict[str, Any], prefix: str = "") -> Any:
    nested: dict[str, dict[str, Any]] = {}
    flat: dict[str, Any] = {}
    names = {f.name for f in dataclasses.fields(config)}
    for key, value in overrides.items():
        head, _, rest = key.partition(".")
        if head not in names:
            raise DcctError(f"unknown config field {prefix + key!r}; `dcct train --help-config` lists them")
        if rest:
            nested.setdefault(head, {})[rest] = value
        elif dataclasses.is_dataclass(getattr(config, head)) and isinstance(value, dict):
            nested.setdefault(head, {}).update(value)
        else:
            flat[head] = value
    for head, sub in nested.items():
        flat[head] = _replace(getattr(config, head), sub, f"{prefix}{head}.")
    try:
        return dataclasses.replace(config, **flat)
    except TypeError as exc:
        raise DcctError(f"bad config value: {exc}") from None


#: Pixel methods whose actor had its own head before dcct's family took one too (docs/decisions.md,
#: "Learning core"). A saved config from before then holds no wiring (null or missing), and is read
#: with this, so that its run resumes and its checkpoint loads with the networks it saved.
WIRING_BEFORE_SWITCH = frozenset({"ferm", "svea-cnn", "svea-vit"})


def resolve_config(
    preset_name: str | None = None,
    file_values: dict[str, Any] | None = None,
    overrides: dict[str, Any] | None = None,
) -> TrainConfig:
    """The one precedence rule, for the CLI, sweeps and saved configs alike: the preset's values (for
    the task and method the overrides or the file name), then the file's (a nested dict, or flat
    names: `field_name`), then the dotted-name overrides. The preset is `preset_name`, else the file's,
    else `paper`."""
    values = by_field_names(file_values or {})
    dotted = {field_name(k): v for k, v in (overrides or {}).items()}
    name = str(preset_name or values.get("preset", "paper"))
    task = str(dotted.get("task", values.get("task", "reach")))
    method = str(dotted.get("method", values.get("method", "dcct")))
    values["preset"] = name
    config: TrainConfig = _replace(_replace(preset(name, task, method), values), dotted)
    return config


def config_from_dict(data: dict[str, Any]) -> TrainConfig:
    """A saved config (a run's config.json, a checkpoint's, a policy file's), possibly partial or old."""
    data = by_field_names(data)
    method = data.get("method", "dcct")
    if data.get("actor_own_head") is None and method in METHODS:
        data["actor_own_head"] = method in WIRING_BEFORE_SWITCH
    return resolve_config(None, data)


def load_config_file(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    try:
        data = read_json(path, "config file")
    except FileNotFoundError:
        raise DcctError(f"config file {path} not found") from None
    except (IsADirectoryError, PermissionError, UnicodeDecodeError) as exc:
        raise DcctError(f"config file {path} cannot be read ({exc}); pass a JSON file") from None
    except json.JSONDecodeError as exc:
        raise DcctError(f"config file {path} is not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise DcctError(f"config file {path} must hold a JSON object")
    data.pop("versions", None)  # a saved run config carries its library versions
    return data


def save_config(config: TrainConfig, path: str | Path, extra: dict[str, Any] | None = None) -> None:
    payload = config.to_dict()
    if extra:
        payload.update(extra)
    write_text_whole(path, json.dumps(payload, indent=2) + "\n")
