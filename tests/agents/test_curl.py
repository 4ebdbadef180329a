from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import torch

import dcct.agents.curl as curl_module
from dcct.agents import CurlConfig, SACAgent, SACConfig, info_nce
from dcct.data.frames import observation_shapes
from dcct.data.replay import ReplayBuffer
from dcct.errors import DcctError
from dcct.views import TWO_VIEWS

RENDER, CROP = 12, 8


def demo_batches(buffer: ReplayBuffer, batch_size: int):
    """What the training loop hands `Curl.pretrain`: batches of demo observations."""
    return lambda: buffer.sample_observations(batch_size, demos_only=True)


def test_info_nce_matches_hand_computation():
    g = torch.Generator().manual_seed(0)
    z_a, z_p, W = torch.randn(4, 3, generator=g), torch.randn(4, 3, generator=g), torch.randn(3, 3, generator=g)
    total = 0.0
    for i in range(4):
        scores = [sum(z_a[i, k] * W[k, m] * z_p[j, m] for k in range(3) for m in range(3)) for j in range(4)]
        scores = [float(s) for s in scores]
        total += -(scores[i] - math.log(sum(math.exp(s) for s in scores)))
    assert float(info_nce(z_a, z_p, W)) == pytest.approx(total / 4, rel=1e-5)


def test_info_nce_is_low_for_matching_pairs_and_high_for_shuffled():
    z = torch.nn.functional.normalize(torch.randn(16, 8, generator=torch.Generator().manual_seed(1)), dim=1) * 5
    W = torch.eye(8)
    assert float(info_nce(z, z, W)) < 0.1
    assert float(info_nce(z, z.roll(1, dims=0), W)) > 5


def agent_and_buffer(tiny_encoder, config: CurlConfig, online_steps: int = 0) -> tuple[SACAgent, ReplayBuffer]:
    torch.manual_seed(0)
    agent = SACAgent(tiny_encoder(TWO_VIEWS, CROP), 4, CROP, "cpu", SACConfig(hidden_dim=32), curl=config)
    buffer = ReplayBuffer(observation_shapes(TWO_VIEWS, RENDER), 4, 100, seed=0)
    rng = np.random.default_rng(0)
    for _ in range(2):
        frames = {v: rng.integers(0, 256, (6, 3, RENDER, RENDER), dtype=np.uint8) for v in TWO_VIEWS}
        buffer.add_demo_episode(frames, np.zeros((5, 4)), -np.ones(5))
    obs = {v: np.zeros((3, RENDER, RENDER), np.uint8) for v in TWO_VIEWS}
    for t in range(online_steps):
        buffer.add(obs, np.zeros(4), -1.0, obs, terminated=False, truncated=t % 5 == 4)
    return agent, buffer


def test_pretrain_steps_encoder_once_per_iteration_and_tracks_key_by_ema(tiny_encoder):
    agent, buffer = agent_and_buffer(tiny_encoder, CurlConfig(key_tau=0.05))
    critic_q_before = [p.clone() for p in agent.critic.q.parameters()]

    losses = agent.curl.pretrain(demo_batches(buffer, 8), 3)

    assert len(losses) == 3 and all(np.isfinite(losses))
    steps = {int(s["step"]) for s in agent.curl.optimizer.state.values()}
    assert steps == {3}, "each contrastive step must step the encoder exactly once"
    assert not agent.critic_optimizer.state and not agent.actor_optimizer.state
    assert all(torch.equal(a, b) for a, b in zip(critic_q_before, agent.critic.q.parameters(), strict=True))
    # one more iteration, checked against the EMA formula
    key_before = copy.deepcopy(agent.critic_target.encoder)
    agent.curl.pretrain(demo_batches(buffer, 8), 1)
    for old, query, key in zip(
        key_before.parameters(),
        agent.critic.encoder.parameters(),
        agent.critic_target.encoder.parameters(),
        strict=True,
    ):
        torch.testing.assert_close(key, 0.05 * query + 0.95 * old)


def test_pretrain_uses_demos_only_and_two_independent_crops(tiny_encoder, monkeypatch):
    agent, buffer = agent_and_buffer(tiny_encoder, CurlConfig(), online_steps=20)
    crops = []
    real_crop = curl_module.random_crop

    def spy(obs, out_size, generator=None):
        assert torch.stack([o.float().mean() for o in obs.values()]).min() > 0, "online (all-zero) frames reached CURL"
        out = real_crop(obs, out_size, generator)
        crops.append(out)
        return out

    monkeypatch.setattr(curl_module, "random_crop", spy)
    agent.curl.pretrain(demo_batches(buffer, 16), 2)
    assert len(crops) == 4  # anchor and positive, per iteration
    anchor, positive = crops[0], crops[1]
    assert not torch.equal(anchor["eye_to_hand"], positive["eye_to_hand"])


def test_pretraining_learns_to_pick_the_positive(tiny_encoder):
    # Each frame one flat colour: a crop identifies its observation, so the loss can fall far below
    # chance, log(batch), rather than merely shrinking W toward uniform logits.
    torch.manual_seed(0)
    agent = SACAgent(tiny_encoder(TWO_VIEWS, CROP), 4, CROP, "cpu", SACConfig(hidden_dim=32), curl=CurlConfig(lr=1e-2))
    buffer = ReplayBuffer(observation_shapes(TWO_VIEWS, RENDER), 4, 10, seed=0)
    rng = np.random.default_rng(0)
    for _ in range(2):
        colours = rng.integers(0, 256, (6, 3, 1, 1), dtype=np.uint8)
        frames = {v: np.broadcast_to(colours, (6, 3, RENDER, RENDER)) for v in TWO_VIEWS}
        buffer.add_demo_episode(frames, np.zeros((5, 4)), -np.ones(5))
    losses = agent.curl.pretrain(demo_batches(buffer, 8), 100)
    assert np.mean(losses[:10]) > 0.8 * math.log(8)
    assert np.mean(losses[-10:]) < 0.5 * math.log(8)


def test_curl_during_rl_is_off_by_default_and_can_be_turned_on(tiny_encoder, batch_factory):
    agent, _ = agent_and_buffer(tiny_encoder, CurlConfig())
    assert "curl_loss" not in agent.update(batch_factory(), step=1)
    agent, _ = agent_and_buffer(tiny_encoder, CurlConfig(during_rl=True, update_every=2))
    assert "curl_loss" in agent.update(batch_factory(), step=2)
    assert "curl_loss" not in agent.update(batch_factory(), step=3)


def test_pretrain_runs_the_configured_iterations_and_needs_demos(tiny_encoder):
    agent, buffer = agent_and_buffer(tiny_encoder, CurlConfig(iterations=2))
    assert len(agent.curl.pretrain(demo_batches(buffer, 4))) == 2
    with pytest.raises(DcctError, match="demonstrations"):
        agent.curl.pretrain(demo_batches(ReplayBuffer(observation_shapes(TWO_VIEWS, RENDER), 4, 10), 4), 1)
