"""Tiny encoders and batches so agent tests run in milliseconds."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import pytest
import torch
from torch import nn

from dcct.data.pixels import to_unit_float
from dcct.data.replay import Batch
from dcct.models.base import Encoder, SplitEncoder
from dcct.views import TWO_VIEWS, VIEW_CHANNELS

RENDER, CROP, ACTION_DIM = 12, 8, 4


class TinyEncoder(Encoder):
    """One stride-2 conv per view, concatenated, Linear, LayerNorm. Checks it gets crops."""

    def __init__(self, views: Sequence[str], image_size: int, feature_dim: int = 6):
        super().__init__()
        self.views, self.feature_dim, self.image_size = tuple(views), feature_dim, image_size
        self.convs = nn.ModuleDict({v: nn.Conv2d(VIEW_CHANNELS[v], 4, 3, stride=2) for v in self.views})
        side = (image_size - 3) // 2 + 1
        self.fc = nn.Linear(4 * side * side * len(self.views), feature_dim)
        self.norm = nn.LayerNorm(feature_dim)

    def forward(self, obs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        for v in self.views:
            assert obs[v].shape[-2:] == (self.image_size, self.image_size), "encoder got an uncropped image"
        h = torch.cat([self.convs[v](to_unit_float(obs[v])).flatten(1) for v in self.views], dim=1)
        return self.norm(self.fc(h))


class TinySplitEncoder(SplitEncoder):
    """TinyEncoder's layers as a trunk (the convs) and a head (Linear, LayerNorm)."""

    def __init__(self, views: Sequence[str], image_size: int, feature_dim: int = 6):
        super().__init__()
        self.views, self.feature_dim, self.image_size = tuple(views), feature_dim, image_size
        self.convs = nn.ModuleDict({v: nn.Conv2d(VIEW_CHANNELS[v], 4, 3, stride=2) for v in self.views})
        side = (image_size - 3) // 2 + 1
        self.head = nn.Sequential(nn.Linear(4 * side * side * len(self.views), feature_dim), nn.LayerNorm(feature_dim))

    def trunk(self, obs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        return torch.cat([self.convs[v](to_unit_float(obs[v])).flatten(1) for v in self.views], dim=1)


def random_batch(views: Sequence[str] = TWO_VIEWS, size: int = RENDER, batch: int = 8, seed: int = 0) -> Batch:
    g = torch.Generator().manual_seed(seed)

    def images() -> dict[str, torch.Tensor]:
        return {
            v: torch.randint(0, 256, (batch, VIEW_CHANNELS[v], size, size), generator=g, dtype=torch.uint8)
            for v in views
        }

    return Batch(
        obs=images(),
        action=torch.rand(batch, ACTION_DIM, generator=g) * 2 - 1,
        reward=-torch.randint(0, 2, (batch, 1), generator=g).float(),
        next_obs=images(),
        not_done=torch.ones(batch, 1),
        is_demo=torch.zeros(batch, dtype=torch.bool),
        discount=torch.full((batch, 1), 0.99),
        relabelled=torch.zeros(batch, dtype=torch.bool),
    )


@pytest.fixture
def tiny_split_encoder() -> Callable[..., TinySplitEncoder]:
    return lambda views=TWO_VIEWS, image_size=CROP, feature_dim=6: TinySplitEncoder(views, image_size, feature_dim)


@pytest.fixture
def tiny_encoder() -> Callable[..., TinyEncoder]:
    return lambda views=TWO_VIEWS, image_size=CROP, feature_dim=6: TinyEncoder(views, image_size, feature_dim)


@pytest.fixture
def batch_factory() -> Callable[..., Batch]:
    return random_batch
