"""SAC's hyperparameters: FERM's simulation recipe, and the sample-efficiency options beside it."""

from __future__ import annotations

from dataclasses import dataclass

from dcct.agents.precision import PRECISIONS, Precision
from dcct.errors import DcctError
from dcct.limits import check_learning_rate, check_sizes


@dataclass(frozen=True)
class SACConfig:
    """SAC hyperparameters; the defaults are FERM's simulation recipe (docs/decisions.md)."""

    batch_size: int = 128
    """Transitions per update (the training loop samples this many)."""
    discount: float = 0.99
    """Discount factor gamma."""
    actor_lr: float = 1e-3
    """Adam learning rate of the actor."""
    critic_lr: float = 1e-3
    """Adam learning rate of the Q heads and of the encoder the critic owns (FERM: both 1e-3)."""
    alpha_lr: float = 1e-4
    """Adam learning rate of log(alpha); 0 keeps alpha fixed at `init_temperature` (SB3's sparse-Fetch
    recipe fixes it near 0.05)."""
    actor_beta: float = 0.9
    """Adam beta1 of the actor."""
    critic_beta: float = 0.9
    """Adam beta1 of the critic."""
    alpha_beta: float = 0.5
    """Adam beta1 of the temperature."""
    init_temperature: float = 0.1
    """Initial entropy coefficient alpha."""
    target_entropy: float | None = None
    """Target policy entropy; None means -|A| (minus the action dimension)."""
    critic_tau: float = 0.01
    """EMA rate of the target Q heads."""
    encoder_tau: float = 0.05
    """EMA rate of the target encoder."""
    actor_update_every: int = 2
    """Update the actor and alpha every this many calls to `update`."""
    actor_warmup_updates: int = 0
    """The first this many updates train the critic only (0: none, as FERM). With a BC-pretrained
    actor (`bc_pretrain.iterations`), this keeps an untrained critic from pushing it around."""
    target_update_every: int = 2
    """Update the target networks every this many calls to `update`."""
    hidden_dim: int = 1024
    """Width of the two hidden layers of the actor and of each Q head."""
    log_std_min: float = -10.0
    """Lower bound of the actor's log std (reached through a tanh rescale)."""
    log_std_max: float = 2.0
    """Upper bound of the actor's log std."""
    precision: Precision = "fp32"
    """Precision of the encoders' forward and backward passes: fp32, or bf16 (autocast; the heads, losses
    and optimizer state stay fp32). Measured in docs/performance.md; check a learning curve before relying on it."""
    bc_weight: float = 0.0
    """Weight of a behaviour-cloning term on the demo transitions of each batch (0: off, as the paper).
    The actor loss adds bc_weight * mean|Q| * ||pi(o) - a_demo||^2 averaged over the batch's demo rows,
    where pi(o) is the deterministic action; scaling by the batch's mean |Q| (detached) keeps the
    balance independent of the reward scale, as in TD3+BC (Fujimoto & Gu 2021)."""
    bc_q_filter: bool = True
    """Clone a demo action only where the critic rates it above the policy's own action,
    min Q(o, a_demo) > min Q(o, pi(o)) (the Q-filter of Nair et al. 2018)."""
    critic_layer_norm: bool = False
    """LayerNorm after each hidden layer of the Q heads (RLPD, Ball et al. 2023). It bounds how far
    Q can extrapolate to actions the data never took, the critic's optimism that drives the actor
    away from the demos."""
    clip_target_q: bool = False
    """Clip the Bellman target to [-1/(1-discount), 0], the range of any return of Fetch's sparse
    -1/0 reward (HER's baselines clip it so). Only valid for rewards in [-1, 0]."""
    compile: bool = False
    """torch.compile the critic's encoder and its target copy in place (`nn.Module.compile`), so
    checkpoints keep their names. The first updates pay the compile time (docs/performance.md)."""

    def __post_init__(self) -> None:
        for name in ("actor_lr", "critic_lr"):
            check_learning_rate(getattr(self, name), f"SAC {name}")
        check_learning_rate(self.alpha_lr, "SAC alpha_lr", zero_means="keeps alpha at init_temperature")
        check_sizes("sac", {"hidden_dim": self.hidden_dim, "batch_size": self.batch_size})
        if not isinstance(self.actor_warmup_updates, int) or self.actor_warmup_updates < 0:
            raise DcctError(
                f"SAC actor_warmup_updates must be a non-negative integer, got {self.actor_warmup_updates!r}"
            )
        for name in ("batch_size", "actor_update_every", "target_update_every", "hidden_dim"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise DcctError(f"SAC {name} must be a positive integer, got {value!r}")
        for name in ("critic_tau", "encoder_tau"):
            if not 0.0 < getattr(self, name) <= 1.0:
                raise DcctError(f"SAC {name} must be in (0, 1], got {getattr(self, name)!r}")
        if not 0.0 <= self.discount <= 1.0:
            raise DcctError(f"SAC discount must be in [0, 1], got {self.discount!r}")
        if self.clip_target_q and self.discount >= 1.0:
            raise DcctError("SAC clip_target_q needs discount < 1 (the bound is -1/(1-discount)); lower --sac.discount")
        if not self.init_temperature > 0:
            raise DcctError(f"SAC init_temperature must be > 0, got {self.init_temperature!r}")
        if self.precision not in PRECISIONS:
            raise DcctError(f"unknown SAC precision {self.precision!r}; choose from " + ", ".join(PRECISIONS))
        if not self.bc_weight >= 0:
            raise DcctError(f"SAC bc_weight must be >= 0, got {self.bc_weight!r}")
        if not self.log_std_min < self.log_std_max:
            raise DcctError(f"SAC log_std_min {self.log_std_min} must be below log_std_max {self.log_std_max}")
