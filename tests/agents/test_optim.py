"""The fused Adam that every agent uses follows the same update rule as PyTorch's reference Adam."""

from __future__ import annotations

import copy

import torch
from torch import nn

from dcct.agents.optim import adam


def test_fused_adam_matches_the_reference_adam():
    torch.manual_seed(0)
    net = nn.Sequential(nn.Linear(6, 16), nn.ReLU(), nn.Linear(16, 2))
    reference = copy.deepcopy(net)
    initial = copy.deepcopy(net)
    ours_opt = adam(net.parameters(), lr=1e-3, betas=(0.5, 0.999))
    ref_opt = torch.optim.Adam(reference.parameters(), lr=1e-3, betas=(0.5, 0.999), foreach=False)
    assert ours_opt.defaults["fused"] is True
    for step in range(5):
        x = torch.randn(32, 6, generator=torch.Generator().manual_seed(step))
        for model, opt in ((net, ours_opt), (reference, ref_opt)):
            opt.zero_grad()
            model(x).square().mean().backward()
            opt.step()
    for mine, ref in zip(net.parameters(), reference.parameters(), strict=True):
        torch.testing.assert_close(mine, ref, rtol=1e-5, atol=1e-6)
    assert not torch.equal(net[0].weight, initial[0].weight)  # it did train


def test_fused_adam_trains_a_zero_dim_temperature():
    log_alpha = torch.tensor(0.0, requires_grad=True)
    opt = adam([log_alpha], lr=0.1)
    (log_alpha * 2.0).backward()
    opt.step()
    assert log_alpha.item() < 0.0
