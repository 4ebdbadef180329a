"""The training configuration: one typed dataclass tree, two presets, file and CLI overrides.

Precedence: the preset's values, then a config file (`--config FILE.json`), then command-line
overrides (`--eval-every 500`, `--sac.batch-size 64`, `--encoder.transformer.embed-dim 32`).
"""

from __future__ import annotations

import copy
import dataclasses
import json
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dcct.agents.asym_sac import ACTOR_ROWS as PRIVILEGED_ACTOR_ROWS
from dcct.agents.curl import CurlConfig
from dcct.agents.ibrl import IBRLConfig
from dcct.agents.sac_config import SACConfig
from dcct.agents.strong_augment import check_strong_for
from dcct.agents.svea import SVEAConfig
from dcct.envs.multisample import check_multisample
from dcct.envs.tasks import check_action_repeat, get_task
from dcct.errors import DcctError
from dcct.files import write_text_whole
from dcct.limits import check_seed
from dcct.methods import METHODS, ORACLES, MethodSpec, get_method
from dcct.models.config import CPU, PAPER, EncoderConfig
from dcct.registry import DEVICES, PRESETS
from dcct.train.config_check import check_config_tree, read_json
from dcct.train.config_rules import _flag, check_fields_of_the_wiring

#: The goals `hindsight_rerender` relabels with (HER's strategies that fit whole-episode copies).
HINDSIGHT_STRATEGIES = ("final", "future")


@dataclass(frozen=True)
class TrainConfig:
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
    bc_pretrain_iterations: int = 0
    """Actor steps of behaviour cloning on the demos alone, after CURL pretraining and before the first
    env step (MoDem's BC seeding), so that the first episodes come from a policy that imitates the
    expert. The encoder is not trained by it (features detached). Pair it with a small
    `init_random_steps`, or the random steps overwrite what it gave. 0: off (the paper)."""
    expert_reset_share: float = 0.0
    """Share of training episodes, at step 0, that start where the scripted expert is after a random
    1 to `expert_reset_max_steps` steps from the episode's own reset (a curriculum of demo-like
    states; the expert reads privileged state only to place the scene). Falls linearly to 0 at
    `expert_reset_until` of the run. 0: every episode starts from the task's reset (the paper).
    Evaluation always uses the task's reset."""
    expert_reset_until: float = 0.5
    """Fraction of `steps` after which no training episode starts from an expert state."""
    expert_reset_max_steps: int = 25
    """Most expert steps taken before such an episode starts (uniform from 1)."""
    hindsight_rerender: bool = False
    """Pixel methods: store each training episode a second time, relabelled with the goal its last frame
    achieved (HER's `final` strategy): its frames are rendered again with the goal marker there, and its
    rewards recomputed with Fetch's 0.05 m rule. The simulator redraws the marker (`dcct.envs.rerender`),
    so this exists only in simulation; the agent still sees only pixels and the encoder still learns
    through the critic. Costs one render per env step and twice the replay slots. False: off (the paper).
    `hindsight_strategy` and `hindsight_copies` choose the goals."""
    hindsight_strategy: str = "final"
    """Which goals `hindsight_rerender` relabels with. `final`: one copy of the whole episode, with the
    goal of its last frame. `future` (HER's default): `hindsight_copies` copies, each the episode up to
    a frame t drawn uniformly from 1..T and relabelled with the goal achieved at t, so that every
    stored step's goal is one it reached later. A copy renders t frames, T/2 on average."""
    hindsight_copies: int = 1
    """How many relabelled copies of each episode `hindsight_strategy` `future` stores, 1 to 8 (HER
    uses 4 goals per transition; each copy costs T/2 renders). `final` stores one."""
    hindsight_min_move: float = 0.0
    """Store a relabelled copy only when its goal (the achieved goal at its last frame) lies at least
    this many metres from the episode's first achieved goal; 0.05 keeps only the copies in which the
    block moved past Fetch's success threshold. 0: every copy (HER)."""
    actor_own_head: bool | None = None
    """How the actor reads the pixels. True: its own Linear -> LayerNorm head over the critic's detached
    trunk, as FERM's and SVEA's code (every pixel method's wiring, `MethodSpec.actor_own_head`). False:
    the critic encoder's whole output, detached, as DrQ-v2. Both presets set the method's own; None
    (outside a preset) means the same. A saved config without it is read with the wiring it was
    trained with (`WIRING_BEFORE_SWITCH`)."""
    her_ratio: float = 0.0
    """state-sac and `privileged_critic` only: share of each batch's online transitions relabelled with a
    goal their episode achieved later (HER's "future" strategy; 0.8 is SB3/Zoo's n_sampled_goal 4),
    rewards recomputed with Fetch's 0.05 m rule. 0: off (the paper preset). A pixel method alone cannot
    use it: its goal is in pixels."""
    privileged_critic: bool = False
    """PRIVILEGED TRAINING (results name it `<method>-asym`): train the method's pixel encoder and actor
    against the `state-sac` oracle as critic (asymmetric actor-critic, Pinto et al. 2017). The critic
    reads Fetch's state and relabels its goals with `her_ratio`; the actor maximises its Q at the
    episode's real goal (on the rows `privileged_actor_rows` picks), with the Q-filtered BC term, and is all
    that is deployed: evaluation and exported policies read pixels only. The `sac` fields set both
    halves. False: the method itself (both presets)."""
    privileged_actor_rows: str = "unrelabelled"
    """`privileged_critic` only: which rows of each batch train the pixel actor. `unrelabelled`: the
    rows whose goal was not relabelled (the demo rows and 1 - her_ratio of the online ones). `all`:
    every row, the critic asked at the row's own episode goal, the one its pixels show (results named
    `<method>-asym-allrows`). With the cpu recipe's half-demo batches and her_ratio 0.8, `unrelabelled`
    leaves the actor about 6 online rows in 64."""
    privileged_actor_demo_rows: int | None = None
    """`privileged_critic` only: at most this many of each batch's demo rows train the pixel actor (the
    first ones; the buffer draws them at random), its online rows all kept. With the cpu recipe's
    half-demo batches of 64, the actor's rows are 32 demo rows and about 6 online ones, and their
    forward and backward through the encoder are most of a step: 8 demo rows make the actor's update
    about half as costly (docs/performance.md; results named `<method>-asym-demo<N>`). None: all
    of them."""
    privileged_distill_weight: float = 0.0
    """`privileged_critic` only: weight of a term that pulls the pixel actor's mean action toward the
    oracle's state actor's (the teacher, detached) on the actor's rows, at their own goal, scaled by
    the batch's mean |Q| as the BC term is: weight * mean|Q| * ||pi(o) - pi_state(s, g)||^2. The
    rows come from the pixel actor's own episodes, so this is DAgger's student-teacher scheme on top
    of the Q term (results named `<method>-asym-distill`). 0: off."""
    privileged_aux_weight: float = 0.0
    """`privileged_critic` only: weight of an auxiliary term on the pixel encoder: a linear head on its
    features regresses the critic's standardised state vector (observation and goal) at the row's own
    goal, on the actor's rows, weight * mean|Q| * mean squared error. It asks the pixels for the
    gripper's, the block's and the goal's positions directly, where the Q term asks only through the
    action (results named `<method>-asym-aux`). 0: off."""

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
    ibrl: IBRLConfig = field(default_factory=IBRLConfig)
    """IBRL (`dcct.agents.ibrl`), for the pixel methods: a frozen BC actor proposing actions beside
    the RL actor, the target critic choosing. Off (`ibrl.enabled false`) in both presets."""
    svea: SVEAConfig = field(default_factory=SVEAConfig)
    """SVEA's scheme: svea-cnn and svea-vit, and any pixel method with a strong augmentation
    (`svea.strong`, results named `<method>-aug`; `none` for every other method in both presets)."""

    def __post_init__(self) -> None:
        get_task(self.task)
        spec = self.spec  # an unknown method fails here, by name
        check_seed(self.seed, _flag("seed"))
        check_seed(self.eval_seed_base + self.eval_episodes - 1, f"{_flag('eval_seed_base')} + eval_episodes - 1")
        from dcct.envs.goal_marker import check_goal_marker
        from dcct.envs.saliency import make_saliency  # an unknown --saliency fails before anything is written

        make_saliency(self.saliency)
        check_goal_marker(self.goal_marker)
        check_multisample(self.multisample, _flag("multisample"))
        if self.preset not in PRESETS:
            raise DcctError(f"unknown preset {self.preset!r}; choose from " + ", ".join(PRESETS))
        if self.device not in DEVICES:
            raise DcctError(f"unknown device {self.device!r}; choose from " + ", ".join(DEVICES))
        non_negative = (
            "steps",
            "init_random_steps",
            "eval_every",
            "video_every",
            "demo_episodes",
            "bc_pretrain_iterations",
        )
        positive = (
            "update_every",
            "updates_per_step",
            "eval_episodes",
            "log_every",
            "checkpoint_every",
            "replay_capacity",
            "nstep",
            "threads",
            "expert_reset_max_steps",
            "action_repeat",
        )
        for name in non_negative + positive:
            value = getattr(self, name)
            low = 1 if name in positive else 0
            if not isinstance(value, int) or isinstance(value, bool) or value < low:
                kind = "a positive" if low else "a non-negative"
                raise DcctError(f"{_flag(name)} must be {kind} integer, got {value!r}")
        check_action_repeat(self.action_repeat, name=_flag("action_repeat"))
        counted = ("steps", "init_random_steps", "eval_every", "video_every", "log_every", "checkpoint_every")
        for name in counted:
            if getattr(self, name) % self.action_repeat:
                raise DcctError(
                    f"{_flag(name)} {getattr(self, name)} is not a multiple of {_flag('action_repeat')} "
                    f"{self.action_repeat}; step counts are env steps, so round it to a multiple"
                )
        if not 32 <= self.image_size <= 480:
            raise DcctError(f"{_flag('image_size')} {self.image_size} is out of range; use 32 to 480")
        if not 1 <= self.crop_size <= self.image_size:
            raise DcctError(
                f"{_flag('crop_size')} {self.crop_size} is larger than {_flag('image_size')} {self.image_size}; "
                "the crop must fit in the rendered image"
            )
        if self.demo_fraction is not None and not 0 <= self.demo_fraction <= 1:
            raise DcctError(f"{_flag('demo_fraction')} must be in [0, 1] or none, got {self.demo_fraction}")
        for name in ("expert_reset_share", "expert_reset_until"):
            if not 0 <= getattr(self, name) <= 1:
                raise DcctError(f"{_flag(name)} must be in [0, 1], got {getattr(self, name)}")
        if not 0 <= self.her_ratio <= 1:
            raise DcctError(f"{_flag('her_ratio')} must be in [0, 1], got {self.her_ratio}")
        if not self.privileged_aux_weight >= 0:
            raise DcctError(f"{_flag('privileged_aux_weight')} must be >= 0, got {self.privileged_aux_weight!r}")
        if not self.privileged_distill_weight >= 0:
            raise DcctError(
                f"{_flag('privileged_distill_weight')} must be >= 0, got {self.privileged_distill_weight!r}"
            )
        if self.privileged_actor_rows not in PRIVILEGED_ACTOR_ROWS:
            raise DcctError(
                f"{_flag('privileged_actor_rows')} {self.privileged_actor_rows!r} is unknown; choose from "
                + ", ".join(PRIVILEGED_ACTOR_ROWS)
            )
        if self.hindsight_strategy not in HINDSIGHT_STRATEGIES:
            raise DcctError(
                f"{_flag('hindsight_strategy')} {self.hindsight_strategy!r} is unknown; choose from "
                + ", ".join(HINDSIGHT_STRATEGIES)
            )
        if not 0 <= self.hindsight_min_move <= 1:
            raise DcctError(f"{_flag('hindsight_min_move')} must be in [0, 1] metres, got {self.hindsight_min_move}")
        if not 1 <= self.hindsight_copies <= 8:
            raise DcctError(f"{_flag('hindsight_copies')} must be in 1..8, got {self.hindsight_copies}")
        if self.hindsight_strategy == "final" and self.hindsight_copies != 1:
            raise DcctError(
                f"{_flag('hindsight_copies')} {self.hindsight_copies} would store identical copies: the `final` "
                f"goal is one goal; use {_flag('hindsight_strategy')} future for several"
            )
        check_fields_of_the_wiring(self)
        check_strong_for(self.svea, spec, saliency=self.saliency, privileged=self.privileged_critic)
        if self.bc_pretrain_iterations and self.demo_episodes == 0 and self.demos is None:
            raise DcctError(
                f"{_flag('bc_pretrain_iterations')} clones the demos; set {_flag('demo_episodes')} to 1 or more"
            )
        if self.demo_episodes == 0 and self.demos is None and spec.pretrain:
            raise DcctError(f"method {self.method} pretrains on demos; set {_flag('demo_episodes')} to 1 or more")

    @property
    def spec(self) -> MethodSpec:
        """What the method is made of (`dcct.methods`)."""
        return get_method(self.method)

    @property
    def views(self) -> tuple[str, ...]:
        return self.spec.views

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def with_overrides(self, overrides: dict[str, Any]) -> TrainConfig:
        """A copy with dotted-name overrides applied, e.g. {"sac.batch_size": 64, "steps": 500}."""
        changed: TrainConfig = _replace(self, {current_name(k): v for k, v in overrides.items()})
        return changed


#: Fields that were renamed or moved, old dotted name -> new. Old config files, old policy files and
#: old flags (`--svea.alpha`, `--encoder.embed-dim`) still work.
RENAMED_FIELDS = {
    "svea.alpha": "svea.clean_weight",
    "svea.beta": "svea.aug_weight",
    "encoder.embed_dim": "encoder.transformer.embed_dim",
    "encoder.depth": "encoder.transformer.depth",
    "encoder.num_heads": "encoder.transformer.num_heads",
    "encoder.mlp_ratio": "encoder.transformer.mlp_ratio",
    "encoder.svea_vit_patch_size": "encoder.svea_vit.patch_size",
    "encoder.svea_vit_embed_dim": "encoder.svea_vit.embed_dim",
    "encoder.svea_vit_depth": "encoder.svea_vit.depth",
    "encoder.svea_vit_heads": "encoder.svea_vit.num_heads",
    "encoder.svea_vit_mlp_ratio": "encoder.svea_vit.mlp_ratio",
}


def current_name(dotted: str) -> str:
    """The field's name now, for a dotted name that may be an old one (`RENAMED_FIELDS`)."""
    return RENAMED_FIELDS.get(dotted, dotted)


def _renamed(data: dict[str, Any]) -> dict[str, Any]:
    """A nested config dict with old fields moved to their new places (a new name already set wins)."""
    data = copy.deepcopy(data)
    for old, new in RENAMED_FIELDS.items():
        *old_path, old_leaf = old.split(".")
        parent: Any = data
        for part in old_path:
            parent = parent.get(part) if isinstance(parent, dict) else None
        if not isinstance(parent, dict) or old_leaf not in parent:
            continue
        value = parent.pop(old_leaf)
        *new_path, new_leaf = new.split(".")
        target = data
        for part in new_path:
            target = target.setdefault(part, {})
        target.setdefault(new_leaf, value)
    return data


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
            demo_fraction=0.5,
            nstep=3,
            expert_reset_share=0.5,
            expert_reset_until=0.5,
            encoder=CPU,
            sac=SACConfig(batch_size=64, bc_weight=0.4),
            curl=CurlConfig(iterations=1000, batch_size=64),
            # The state oracle alone may relabel goals (HER, SB3/Zoo's n_sampled_goal 4): docs/training.md.
            her_ratio=0.8 if method in ORACLES else 0.0,
            **own,
        )
    raise DcctError(f"unknown preset {name!r}; choose from " + ", ".join(PRESETS))


# ------------------------------------------------------------------ overrides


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


def _replace(config: Any, overrides: dict[str, Any]) -> Any:
    nested: dict[str, dict[str, Any]] = {}
    flat: dict[str, Any] = {}
    names = {f.name for f in dataclasses.fields(config)}
    for key, value in overrides.items():
        head, _, rest = key.partition(".")
        if head not in names:
            raise DcctError(f"unknown config field {key!r}; `dcct train --help-config` lists them")
        if rest:
            nested.setdefault(head, {})[rest] = value
        elif dataclasses.is_dataclass(getattr(config, head)) and isinstance(value, dict):
            nested.setdefault(head, {}).update(value)
        else:
            flat[head] = value
    for head, sub in nested.items():
        flat[head] = _replace(getattr(config, head), sub)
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
    the task and method the overrides or the file name), then the file's (a nested dict, old field
    names allowed), then the dotted-name overrides. The preset is `preset_name`, else the file's,
    else `paper`."""
    values = _renamed(dict(check_config_tree(file_values or {}, TrainConfig)))
    dotted = {current_name(k): v for k, v in (overrides or {}).items()}
    name = str(preset_name or values.get("preset", "paper"))
    task = str(dotted.get("task", values.get("task", "reach")))
    method = str(dotted.get("method", values.get("method", "dcct")))
    values["preset"] = name
    config: TrainConfig = _replace(_replace(preset(name, task, method), values), dotted)
    return config


def config_from_dict(data: dict[str, Any]) -> TrainConfig:
    """A saved config (a run's config.json, a checkpoint's, a policy file's), possibly partial or old."""
    data = _renamed(check_config_tree(data, TrainConfig))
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
