"""A sampled batch of transitions, as the replay buffer hands it to an agent."""

from __future__ import annotations

from dataclasses import dataclass

from torch import Tensor


@dataclass
class Batch:
    """A batch of transitions on the training device. Images are uint8 (B, C, H, W), uncropped (state
    vectors: float32 (B, D))."""

    obs: dict[str, Tensor]
    """Observation o, view name -> uint8 (B, C, H, W)."""
    action: Tensor
    """Action a, float32 (B, action_dim)."""
    reward: Tensor
    """Reward r, float32 (B, 1)."""
    next_obs: dict[str, Tensor]
    """Next observation o', view name -> uint8 (B, C, H, W)."""
    not_done: Tensor
    """1 - d, float32 (B, 1): 0 where the episode terminated at o' (never in Fetch, whose episodes
    only truncate), so the agent does not bootstrap from o'."""
    is_demo: Tensor
    """bool (B,): True for transitions from the demonstrations."""
    discount: Tensor
    """float32 (B, 1): the factor of the bootstrap from o', gamma^m * (1 - d), where m is the number of
    rewards summed into `reward` (m = `nstep`, fewer where the episode ends first)."""
    relabelled: Tensor
    """bool (B,): True for rows whose goal hindsight relabelling replaced (their images, if any, still
    show the episode's own goal)."""
    own_goal_obs: dict[str, Tensor] | None = None
    """The views of `obs` that relabelling writes goals into, as stored: every row at its own
    episode's goal, the one its images show. None when the buffer does not relabel."""
