"""The divergence guard: a non-finite loss, gradient norm or parameter stops the run.

Costs. The agent's update already returns its losses as Python floats (one device sync per update,
there before the guard), so checking them is free. Gradient norms are folded into one flag on the
device by an optimizer pre-step hook, without a sync. Parameters and optimizer moments are checked
together with that flag in one sync, once per log window and before every checkpoint, so a
poisoned state is never written over the last good checkpoint.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from typing import Any

import torch

from dcct.errors import DcctError


class TrainingDiverged(DcctError):
    """A loss, gradient norm or parameter became NaN or infinite. The CLI exits with status 3."""

    exit_status = 3


def _optimizers(agent: Any) -> dict[str, torch.optim.Optimizer]:
    found = {name: opt for name, opt in vars(agent).items() if isinstance(opt, torch.optim.Optimizer)}
    curl = getattr(agent, "curl", None)
    if curl is not None:
        found.update({f"curl_{n}": o for n, o in vars(curl).items() if isinstance(o, torch.optim.Optimizer)})
    return found


def float_tensors(tree: Any) -> Iterator[torch.Tensor]:
    if isinstance(tree, torch.Tensor):
        if tree.is_floating_point() and tree.numel():
            yield tree
    elif isinstance(tree, Mapping):
        for value in tree.values():
            yield from float_tensors(value)
    elif isinstance(tree, list | tuple):
        for value in tree:
            yield from float_tensors(value)


#: Fetch's sparse reward is -1 or 0, so no return, and no true Q value, is above 0.
MAX_RETURN = 0.0
#: How far above `MAX_RETURN` a window's mean Q must be before it is reported (noise stays quiet).
OVERESTIMATE_MARGIN = 1.0


def overestimation_warning(mean_q: float | None, step: int) -> str | None:
    """The warning to log when a log window's mean Q is above any return the reward allows, else None.

    A finite Q above the bound does not stop the run (the guard stops only non-finite values), but it
    says the critic is bootstrapping on its own overestimates, which no more data corrects."""
    if mean_q is None or not math.isfinite(mean_q) or mean_q <= MAX_RETURN + OVERESTIMATE_MARGIN:
        return None
    return (
        f"warning: the mean Q is {mean_q:+.1f} at step {step}, above {MAX_RETURN:g}, the largest return of "
        "Fetch's -1/0 reward: the critic overestimates; --sac.clip-target-q true bounds its targets"
    )


class OverestimationWatch:
    """`overestimation_warning` once per process (a resumed run says it again)."""

    def __init__(self) -> None:
        self.warned = False

    def check(self, mean_q: float | None, step: int) -> str | None:
        warning = None if self.warned else overestimation_warning(mean_q, step)
        self.warned = self.warned or warning is not None
        return warning


class DivergenceGuard:
    """Watches one agent. `check_metrics` after each update; `check_state` once per window and before saving."""

    def __init__(self, agent: Any):
        self.agent = agent
        self._bad_grads: dict[str, torch.Tensor] = {}
        for name, optimizer in _optimizers(agent).items():
            optimizer.register_step_pre_hook(self._grad_hook(name))

    def _grad_hook(self, name: str) -> Any:
        def hook(optimizer: torch.optim.Optimizer, args: Any, kwargs: Any) -> None:
            grads = [p.grad for group in optimizer.param_groups for p in group["params"] if p.grad is not None]
            if not grads:
                return
            finite = torch.isfinite(torch.stack(torch._foreach_norm(grads)).sum())
            flag = self._bad_grads.get(name)
            self._bad_grads[name] = ~finite if flag is None else flag | ~finite

        return hook

    @staticmethod
    def check_metrics(metrics: Mapping[str, float], where: str) -> None:
        """Raise `TrainingDiverged` if a value the update returned is NaN or infinite."""
        for name, value in metrics.items():
            if not math.isfinite(value):
                raise TrainingDiverged(f"training diverged {where}: {name} is {value}")

    def check_state(self, where: str) -> None:
        """One device sync: gradient norms since the last call, every parameter and optimizer moment."""
        tensors = list(float_tensors(self.agent.state_dict()))
        names = list(self._bad_grads)
        # A sum is NaN or infinite when any element is, and costs a 17th of isfinite().all() on CPU.
        flags = [self._bad_grads[n] for n in names] + [~torch.isfinite(t.sum()) for t in tensors]
        if not flags:
            return
        bad = torch.stack([f.to(flags[0].device) for f in flags]).cpu().tolist()  # the one sync
        self._bad_grads.clear()
        for name, is_bad in zip(names, bad, strict=False):
            if is_bad:
                raise TrainingDiverged(f"training diverged {where}: a gradient norm of {name} is NaN or infinite")
        if any(bad[len(names) :]):
            raise TrainingDiverged(f"training diverged {where}: a parameter or optimizer state is NaN or infinite")
