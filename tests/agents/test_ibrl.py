"""IBRL: the frozen BC actor proposes beside the RL actor, and the target critic picks, when acting
and in the Bellman target; the BC actor learns the demos first and stays frozen after."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn

from dcct.agents import SACAgent, SACConfig
from dcct.agents.ibrl import BCActor, IBRLConfig, ImitationProposer, take_higher
from dcct.agents.networks import mlp
from dcct.errors import DcctError


class QAround(nn.Module):
    """Twin Q heads that rate an action by its closeness to `best`: -|a - best|^2 (both heads)."""

    def __init__(self, best: torch.Tensor):
        super().__init__()
        self.best = best

    def forward(self, features: torch.Tensor, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        q = -(action - self.best).pow(2).sum(-1, keepdim=True)
        return q, q


def make(tiny_encoder, bc_lr: float = 1e-4) -> SACAgent:
    torch.manual_seed(0)
    bc = ImitationProposer(BCActor(tiny_encoder(), mlp(6, 16, 4)), IBRLConfig(enabled=True, bc_lr=bc_lr))
    return SACAgent(tiny_encoder(), 4, 8, "cpu", SACConfig(hidden_dim=16), ibrl=bc)


def one_obs(batch) -> dict[str, np.ndarray]:
    return {v: x[0].numpy() for v, x in batch.obs.items()}


def test_acting_takes_the_proposal_the_target_critic_rates_higher(tiny_encoder, batch_factory):
    agent = make(tiny_encoder)
    obs = one_obs(batch_factory(size=12))
    rl = agent.act(obs, eval_mode=True)  # not frozen yet: the RL actor alone
    agent.ibrl.freeze()
    bc = agent.imitation_action(obs)
    assert not np.allclose(rl, bc)
    agent.critic_target.q = QAround(torch.from_numpy(bc))
    np.testing.assert_allclose(agent.act(obs, eval_mode=True), bc, atol=1e-6)
    agent.critic_target.q = QAround(torch.from_numpy(rl))
    np.testing.assert_allclose(agent.act(obs, eval_mode=True), rl, atol=1e-6)


def test_the_target_bootstraps_from_the_higher_proposal_without_entropy_for_bc(tiny_encoder, batch_factory):
    agent = make(tiny_encoder)
    agent.ibrl.freeze()
    batch = batch_factory(size=12)
    next_obs = agent.augment(batch.next_obs)
    proposal = agent.ibrl.propose(next_obs)
    agent.critic_target.q = QAround(proposal[0])  # row 0's BC action is the best there is
    torch.manual_seed(5)
    target, bc_taken = agent._target_q(next_obs, batch.reward, batch.discount)
    q_bc = -(proposal - proposal[0]).pow(2).sum(-1, keepdim=True)
    torch.manual_seed(5)
    policy = agent.actor(agent.actor_features(next_obs))
    q_rl = -(policy.action - proposal[0]).pow(2).sum(-1, keepdim=True)
    soft = batch.reward + batch.discount * (q_rl - agent.alpha * policy.log_prob)
    expected = torch.where(take_higher(q_rl, q_bc), batch.reward + batch.discount * q_bc, soft)
    torch.testing.assert_close(target, expected)
    assert bool(take_higher(q_rl, q_bc)[0]), "row 0 takes the BC action"
    assert torch.equal(bc_taken, take_higher(q_rl, q_bc))


def test_the_bc_actor_learns_the_demos_then_stays_frozen(tiny_encoder, batch_factory):
    agent = make(tiny_encoder, bc_lr=1e-3)
    batch = batch_factory(size=12)
    obs = agent.augment(batch.obs)
    losses = [agent.ibrl.train_step(obs, batch.action) for _ in range(60)]
    assert losses[-1] < 0.5 * losses[0]
    agent.ibrl.freeze()
    before = [p.clone() for p in agent.ibrl.actor.parameters()]
    agent.update(batch, step=0)
    assert all(torch.equal(a, b) for a, b in zip(before, agent.ibrl.actor.parameters(), strict=True))
    with pytest.raises(DcctError, match="frozen"):
        agent.ibrl.train_step(obs, batch.action)


def test_a_checkpoint_keeps_the_bc_actor_and_that_it_is_frozen(tiny_encoder, batch_factory):
    agent = make(tiny_encoder)
    agent.ibrl.train_step(agent.augment(batch_factory(size=12).obs), batch_factory(size=12).action)
    agent.ibrl.freeze()
    other = make(tiny_encoder)
    other.load_state_dict(agent.state_dict())
    assert other.ibrl.frozen
    for a, b in zip(agent.ibrl.actor.parameters(), other.ibrl.actor.parameters(), strict=True):
        assert torch.equal(a, b)
    plain = SACAgent(tiny_encoder(), 4, 8, "cpu", SACConfig(hidden_dim=16))
    with pytest.raises(DcctError, match="disagree on IBRL"):
        plain.load_state_dict(agent.state_dict())
