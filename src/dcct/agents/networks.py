"""The MLPs of SAC: the tanh-Gaussian actor, the twin Q heads and the critic (encoder + heads)."""

from __future__ import annotations

import math
from typing import NamedTuple

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from dcct.models.base import Encoder

Obs = dict[str, Tensor]


def mlp(in_dim: int, hidden_dim: int, out_dim: int, layer_norm: bool = False) -> nn.Sequential:
    """Two ReLU hidden layers, orthogonally initialised with zero biases (as in CURL/FERM);
    `layer_norm` puts a LayerNorm before each ReLU (RLPD's critic)."""

    def hidden(width_in: int) -> list[nn.Module]:
        return [nn.Linear(width_in, hidden_dim), *([nn.LayerNorm(hidden_dim)] if layer_norm else []), nn.ReLU()]

    net = nn.Sequential(*hidden(in_dim), *hidden(hidden_dim), nn.Linear(hidden_dim, out_dim))
    for layer in net:
        if isinstance(layer, nn.Linear):
            nn.init.orthogonal_(layer.weight)
            nn.init.zeros_(layer.bias)
    return net


class PolicyOutput(NamedTuple):
    mean: Tensor
    """tanh(mu): the deterministic action."""
    action: Tensor
    """tanh(mu + std * noise): a sampled action, differentiable in the actor's weights."""
    log_prob: Tensor
    """log pi(action | o), (B, 1), with the tanh correction."""
    log_std: Tensor
    """The Gaussian's log std before the squash, (B, action_dim)."""


class Actor(nn.Module):
    """Tanh-Gaussian policy on encoder features (the paper's a = tanh(mu + sigma * xi))."""

    def __init__(self, feature_dim: int, action_dim: int, hidden_dim: int, log_std_min: float, log_std_max: float):
        super().__init__()
        self.trunk = mlp(feature_dim, hidden_dim, 2 * action_dim)
        self.log_std_min, self.log_std_max = log_std_min, log_std_max

    def forward(self, features: Tensor) -> PolicyOutput:
        mu, log_std = self.trunk(features).chunk(2, dim=-1)
        # CURL/FERM: squash log_std into [min, max] smoothly instead of clamping it
        log_std = self.log_std_min + 0.5 * (self.log_std_max - self.log_std_min) * (torch.tanh(log_std) + 1)
        noise = torch.randn_like(mu)
        pre_tanh = mu + noise * log_std.exp()
        gaussian_log_prob = (-0.5 * noise.pow(2) - log_std).sum(-1, keepdim=True) - 0.5 * math.log(
            2 * math.pi
        ) * mu.shape[-1]
        action = torch.tanh(pre_tanh)
        log_prob = gaussian_log_prob - torch.log(F.relu(1 - action.pow(2)) + 1e-6).sum(-1, keepdim=True)
        return PolicyOutput(torch.tanh(mu), action, log_prob, log_std)


class TwinQ(nn.Module):
    """Q1 and Q2 heads on (features, action)."""

    def __init__(self, feature_dim: int, action_dim: int, hidden_dim: int, layer_norm: bool = False):
        super().__init__()
        self.q1 = mlp(feature_dim + action_dim, hidden_dim, 1, layer_norm)
        self.q2 = mlp(feature_dim + action_dim, hidden_dim, 1, layer_norm)

    def forward(self, features: Tensor, action: Tensor) -> tuple[Tensor, Tensor]:
        x = torch.cat([features, action], dim=-1)
        return self.q1(x), self.q2(x)


class Critic(nn.Module):
    """The encoder and the twin Q heads on its features."""

    def __init__(self, encoder: Encoder, action_dim: int, hidden_dim: int, layer_norm: bool = False):
        super().__init__()
        self.encoder = encoder
        self.q = TwinQ(encoder.feature_dim, action_dim, hidden_dim, layer_norm)

    def forward(self, obs: Obs, action: Tensor) -> tuple[Tensor, Tensor]:
        return self.q(self.encoder(obs), action)
