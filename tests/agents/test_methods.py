"""One gradient step of every method, built as the training loop builds it (`make_agent`)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dcct.agents import SACConfig, SVEAAgent, make_agent
from dcct.agents.curl import CurlConfig
from dcct.data.frames import observation_shapes
from dcct.data.replay import ReplayBuffer
from dcct.errors import DcctError
from dcct.methods import METHODS
from dcct.models import CPU

# 48 px crops: the smallest round size SVEA's 11-layer CNN accepts; 52 px renders.
RENDER, CROP, ACTION_DIM = 52, 48, 4


@pytest.mark.parametrize("method", list(METHODS))
def test_one_gradient_step_of_each_method(method):
    spec = METHODS[method]
    torch.manual_seed(0)
    # As a run builds it: every method is handed a CURL config; only those that pretrain use it.
    agent = make_agent(
        spec, RENDER, CROP, ACTION_DIM, "cpu", SACConfig(hidden_dim=32), CPU, CurlConfig(), actor_own_head=True
    )
    assert isinstance(agent, SVEAAgent) == (spec.rl == "svea")
    assert (agent.curl is not None) == spec.pretrain
    assert agent.views == spec.views

    buffer = ReplayBuffer(observation_shapes(spec.views, RENDER), ACTION_DIM, 64, seed=0)
    rng = np.random.default_rng(0)
    frames = {v: rng.integers(0, 256, (4, *shape), dtype=np.uint8) for v, shape in buffer.obs_shapes.items()}
    buffer.add_demo_episode(frames, rng.uniform(-1, 1, (3, ACTION_DIM)), -np.ones(3))
    if spec.pretrain:
        assert len(agent.curl.pretrain(lambda: buffer.sample_observations(4, demos_only=True), 1)) == 1

    before = [p.detach().clone() for p in agent.critic.encoder.parameters()]
    metrics = agent.update(buffer.sample(4), step=0)
    assert all(np.isfinite(v) for v in metrics.values()), metrics
    assert any(not torch.equal(b, p) for b, p in zip(before, agent.critic.encoder.parameters(), strict=True))
    action = agent.act({v: f[0] for v, f in frames.items()}, eval_mode=True)
    assert action.shape == (ACTION_DIM,) and np.all(np.abs(action) <= 1)


def test_make_agent_rejects_a_crop_larger_than_the_render():
    with pytest.raises(DcctError, match="crop size"):
        make_agent(METHODS["ferm"], 32, 48, ACTION_DIM, actor_own_head=True)
