"""What every agent a run trains offers the training loop, the evaluation, the guard and the
exporters: the paper's methods and the oracle (`SACAgent` and kin) and the privileged-critic
variant (`AsymmetricSACAgent`) alike. Code outside `dcct.agents` holds agents by this protocol."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol

import numpy as np

from dcct.agents.curl import Curl
from dcct.agents.networks import Actor
from dcct.data.batch import Batch
from dcct.models.base import Encoder


class Agent(Protocol):
    views: tuple[str, ...]
    """The observation entries the agent reads."""
    action_dim: int
    actor: Actor
    """The deployed policy's MLP, over `acting_encoder`'s features."""
    curl: Curl | None
    """Contrastive pretraining on the demos, for the methods that pretrain."""

    def act(self, obs: Mapping[str, np.ndarray], eval_mode: bool) -> np.ndarray:
        """Action for one observation: the mean if `eval_mode`, else a sample."""
        ...

    def update(self, batch: Batch, step: int) -> dict[str, float]:
        """One update on `batch`; returns its metrics."""
        ...

    def acting_encoder(self) -> Encoder:
        """The encoder the actor acts through, as one module (what `dcct export` saves)."""
        ...

    def state_dict(self) -> dict[str, Any]: ...

    def load_state_dict(self, state: Mapping[str, Any]) -> None: ...
