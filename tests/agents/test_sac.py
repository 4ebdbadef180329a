from __future__ import annotations

import copy
import io

import numpy as np
import pytest
import torch
from torch import nn

from dcct.agents import SACAgent, SACConfig, ema_update, soft_bellman_target
from dcct.errors import DcctError

CROP, ACTION_DIM = 8, 4
SMALL = SACConfig(hidden_dim=32)


def params(module: nn.Module) -> list[torch.Tensor]:
    return [p.detach().clone() for p in module.parameters()]


def changed(before: list[torch.Tensor], module: nn.Module) -> bool:
    return any(not torch.equal(b, p) for b, p in zip(before, module.parameters(), strict=True))


def make(tiny_encoder, config: SACConfig = SMALL) -> SACAgent:
    return SACAgent(tiny_encoder(), ACTION_DIM, CROP, "cpu", config)


def test_soft_bellman_target_matches_hand_computation():
    reward = torch.tensor([[-1.0], [0.0]])
    not_done = torch.tensor([[1.0], [0.0]])
    q1, q2 = torch.tensor([[2.0], [5.0]]), torch.tensor([[3.0], [4.0]])
    log_prob = torch.tensor([[-0.5], [1.0]])
    alpha, gamma = 0.2, 0.9
    # row 0: -1 + 0.9 * (min(2, 3) - 0.2 * -0.5) = -1 + 0.9 * 2.1 = 0.89 ; row 1: terminal, just r
    expected = torch.tensor([[0.89], [0.0]])
    got = soft_bellman_target(reward, gamma * not_done, q1, q2, log_prob, alpha)
    torch.testing.assert_close(got, expected)


def test_ema_update_follows_formula():
    torch.manual_seed(0)
    source, target = nn.Linear(3, 2), nn.Linear(3, 2)
    before = params(target)
    ema_update(source, target, 0.3)
    for old, src, new in zip(before, source.parameters(), target.parameters(), strict=True):
        torch.testing.assert_close(new, 0.3 * src + 0.7 * old)


def test_critic_loss_trains_encoder_and_actor_loss_does_not(tiny_encoder, batch_factory):
    torch.manual_seed(0)
    agent = make(tiny_encoder)
    batch = batch_factory()
    encoder_before, q_before, actor_before = params(agent.critic.encoder), params(agent.critic.q), params(agent.actor)

    agent.update(batch, step=1)  # odd step: critic only
    assert changed(encoder_before, agent.critic.encoder)
    assert changed(q_before, agent.critic.q)
    assert not changed(actor_before, agent.actor)

    encoder_before, q_before = params(agent.critic.encoder), params(agent.critic.q)
    agent.critic_optimizer.zero_grad(set_to_none=True)
    features = agent.critic.encoder(agent.augment(batch.obs)).detach()
    agent._update_actor_and_alpha(features, features, batch.action, batch.is_demo)
    assert changed(actor_before, agent.actor)
    assert not changed(encoder_before, agent.critic.encoder)
    assert not changed(q_before, agent.critic.q)
    assert all(p.grad is None for p in agent.critic.parameters()), "the actor loss left gradients in the critic"
    assert all(p.requires_grad for p in agent.critic.parameters()), "the critic heads were left frozen"


def test_update_feeds_the_actor_detached_features(tiny_encoder, batch_factory, monkeypatch):
    torch.manual_seed(0)
    agent = make(tiny_encoder)
    real_actor_update = agent._update_actor_and_alpha
    seen = []

    def spy(features, critic_features, action, is_demo):
        grads_before = [p.grad.clone() for p in agent.critic.encoder.parameters()]  # left by the critic loss
        metrics = real_actor_update(features, critic_features, action, is_demo)
        grads_after = [p.grad for p in agent.critic.encoder.parameters()]
        seen.append(
            (features.requires_grad, all(torch.equal(a, b) for a, b in zip(grads_before, grads_after, strict=True)))
        )
        return metrics

    monkeypatch.setattr(agent, "_update_actor_and_alpha", spy)
    agent.update(batch_factory(), step=0)
    assert seen == [(False, True)]


def test_targets_move_by_their_own_tau_on_schedule(tiny_encoder, batch_factory):
    torch.manual_seed(0)
    config = SACConfig(hidden_dim=32, critic_tau=0.01, encoder_tau=0.05)
    agent = make(tiny_encoder, config)
    batch = batch_factory()
    target_before = copy.deepcopy(agent.critic_target)

    agent.update(batch, step=1)  # not a target step
    assert not changed(params(target_before), agent.critic_target)

    agent.update(batch, step=2)
    for part, tau in (("q", 0.01), ("encoder", 0.05)):
        old = getattr(target_before, part).parameters()
        online = getattr(agent.critic, part).parameters()
        for o, src, new in zip(old, online, getattr(agent.critic_target, part).parameters(), strict=True):
            torch.testing.assert_close(new, tau * src + (1 - tau) * o)


def test_update_reports_metrics_and_actor_every_second_step(tiny_encoder, batch_factory):
    torch.manual_seed(0)
    agent = make(tiny_encoder)
    odd = agent.update(batch_factory(), step=1)
    even = agent.update(batch_factory(), step=2)
    assert {"critic_loss", "q1", "q2", "target_q"} <= set(odd) and "actor_loss" not in odd
    assert {"actor_loss", "alpha", "alpha_loss", "entropy"} <= set(even)
    assert all(np.isfinite(v) for v in even.values())
    assert even["alpha"] == pytest.approx(0.1, rel=1e-2)  # init temperature, one small alpha step


def test_same_seed_gives_identical_first_losses(tiny_encoder, batch_factory):
    def first_metrics() -> dict[str, float]:
        torch.manual_seed(123)
        agent = make(tiny_encoder)
        batch = batch_factory(seed=5)
        return {**agent.update(batch, step=0), **{f"2_{k}": v for k, v in agent.update(batch, step=1).items()}}

    assert first_metrics() == first_metrics()


def test_act_is_deterministic_in_eval_and_bounded(tiny_encoder):
    torch.manual_seed(0)
    agent = make(tiny_encoder)
    rng = np.random.default_rng(0)
    obs = {v: rng.integers(0, 256, (3, 12, 12), dtype=np.uint8) for v in agent.views}
    a1, a2 = agent.act(obs, eval_mode=True), agent.act(obs, eval_mode=True)
    assert a1.shape == (ACTION_DIM,) and a1.dtype == np.float32
    np.testing.assert_array_equal(a1, a2)
    samples = np.stack([agent.act(obs, eval_mode=False) for _ in range(5)])
    assert np.all(np.abs(samples) <= 1) and not np.allclose(samples[0], samples[1])
    with pytest.raises(DcctError, match="eye_in_hand"):
        agent.act({"eye_to_hand": obs["eye_to_hand"]}, eval_mode=True)


def test_actor_log_std_stays_in_bounds(tiny_encoder):
    torch.manual_seed(0)
    agent = make(tiny_encoder)
    features = torch.randn(64, agent.critic.encoder.feature_dim) * 100
    policy = agent.actor(features)
    assert policy.log_std.min() >= -10 and policy.log_std.max() <= 2
    assert policy.action.abs().max() <= 1 and policy.log_prob.shape == (64, 1)


def test_state_dict_round_trip(tiny_encoder, batch_factory):
    torch.manual_seed(0)
    agent = make(tiny_encoder)
    agent.update(batch_factory(), step=0)
    saved = io.BytesIO()
    torch.save(agent.state_dict(), saved)  # like a checkpoint: optimizer states are not shared
    saved.seek(0)
    clone = make(tiny_encoder)
    clone.load_state_dict(torch.load(saved))
    torch.manual_seed(9)
    m1 = agent.update(batch_factory(seed=1), step=2)
    torch.manual_seed(9)
    m2 = clone.update(batch_factory(seed=1), step=2)
    assert m1 == m2


def test_config_rejects_bad_values():
    with pytest.raises(DcctError):
        SACConfig(critic_tau=0.0)
    with pytest.raises(DcctError):
        SACConfig(batch_size=0)
    with pytest.raises(DcctError, match="clip_target_q"):
        SACConfig(clip_target_q=True, discount=1.0)


def test_critic_layer_norm_puts_a_layer_norm_before_each_hidden_relu(tiny_encoder):
    plain = make(tiny_encoder).critic.q.q1
    normed = make(tiny_encoder, SACConfig(hidden_dim=32, critic_layer_norm=True)).critic.q.q1
    assert not any(isinstance(m, nn.LayerNorm) for m in plain)
    kinds = [type(m) for m in normed]
    assert kinds == [nn.Linear, nn.LayerNorm, nn.ReLU, nn.Linear, nn.LayerNorm, nn.ReLU, nn.Linear]
    # the actor is untouched: only the critic is normalised
    assert not any(
        isinstance(m, nn.LayerNorm)
        for m in make(tiny_encoder, SACConfig(hidden_dim=32, critic_layer_norm=True)).actor.trunk
    )


@pytest.mark.parametrize("clip", [False, True])
def test_clip_target_q_bounds_the_target_to_the_sparse_reward_range(tiny_encoder, batch_factory, clip):
    gamma = 0.9
    agent = make(tiny_encoder, SACConfig(hidden_dim=32, discount=gamma, clip_target_q=clip))
    # a target critic that extrapolates far outside [-1/(1-gamma), 0] in both directions
    with torch.no_grad():
        agent.critic_target.q.q1[-1].bias.fill_(50.0)
        agent.critic_target.q.q2[-1].bias.fill_(50.0)
    batch = batch_factory()
    with torch.no_grad():
        high, _ = agent._target_q(agent.augment(batch.next_obs), batch.reward, batch.discount)
        agent.critic_target.q.q1[-1].bias.fill_(-500.0)
        agent.critic_target.q.q2[-1].bias.fill_(-500.0)
        low, _ = agent._target_q(agent.augment(batch.next_obs), batch.reward, batch.discount)
    if clip:
        assert high.max() <= 0.0 and low.min() >= -1 / (1 - gamma) - 1e-5
        assert low.min() == pytest.approx(-1 / (1 - gamma), abs=1e-4)
    else:
        assert high.max() > 10.0 and low.min() < -100.0


def test_a_zero_alpha_lr_keeps_the_temperature_fixed(tiny_encoder, batch_factory):
    config = SACConfig(hidden_dim=32, alpha_lr=0.0, init_temperature=0.05, actor_update_every=1)
    agent = SACAgent(tiny_encoder(), ACTION_DIM, CROP, "cpu", config)
    for step in range(3):
        agent.update(batch_factory(), step)
    assert agent.alpha.item() == pytest.approx(0.05)
    with pytest.raises(DcctError, match="alpha_lr must be a finite number >= 0"):
        SACConfig(alpha_lr=-1e-4)
