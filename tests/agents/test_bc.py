"""Q-filtered behaviour cloning on the demo rows of a batch."""

from __future__ import annotations

import torch
from torch import Tensor, nn

from dcct.agents import SACAgent, SACConfig

CROP, ACTION_DIM = 8, 4


class PeakedQ(nn.Module):
    """Q(s, a) = -||a - best||^2 for both heads: the critic prefers actions near `best`."""

    def __init__(self, best: Tensor):
        super().__init__()
        self.best = best

    def forward(self, features: Tensor, action: Tensor) -> tuple[Tensor, Tensor]:
        q = -(action - self.best).pow(2).sum(-1, keepdim=True)
        return q, q


def agent_with(tiny_encoder, **config) -> SACAgent:
    torch.manual_seed(0)
    return SACAgent(tiny_encoder(), ACTION_DIM, CROP, "cpu", SACConfig(hidden_dim=32, **config))


def test_q_filter_clones_only_demo_actions_the_critic_prefers(tiny_encoder):
    agent = agent_with(tiny_encoder, bc_weight=1.0)
    agent.critic.q = PeakedQ(torch.zeros(ACTION_DIM))
    features = torch.zeros(4, agent.critic.encoder.feature_dim)
    policy_action = torch.full((4, ACTION_DIM), 0.5)
    demo_action = torch.tensor([[0.0] * 4, [0.9] * 4, [0.1] * 4, [0.0] * 4])
    is_demo = torch.tensor([True, True, True, False])  # the last row is online: never cloned
    loss, accepted = agent._bc_loss(features, policy_action, demo_action, is_demo)
    # rows 0 and 2 beat the policy's 0.5 under Q; row 1 does not; row 3 is not a demo
    expected = ((0.5 - 0.0) ** 2 * 4 + (0.5 - 0.1) ** 2 * 4) / 3
    torch.testing.assert_close(loss, torch.tensor(expected))
    torch.testing.assert_close(accepted, torch.tensor(2 / 3))

    agent.config = SACConfig(hidden_dim=32, bc_weight=1.0, bc_q_filter=False)
    loss, accepted = agent._bc_loss(features, policy_action, demo_action, is_demo)
    torch.testing.assert_close(accepted, torch.tensor(1.0))
    torch.testing.assert_close(loss, torch.tensor((1.0 + 0.16 * 4 + 0.64) / 3))


def test_bc_pulls_the_policy_towards_the_demo_actions(tiny_encoder, batch_factory):
    batch = batch_factory(batch=16)
    batch.is_demo[:] = True
    batch.action[:] = torch.tensor([0.7, -0.7, 0.7, -0.7])  # one demo action, so any features can fit it
    target = batch.action

    def distance_after(bc_weight: float) -> float:
        agent = agent_with(tiny_encoder, bc_weight=bc_weight, bc_q_filter=False)
        for step in range(0, 60, 2):
            metrics = agent.update(batch, step=step)
        assert ("bc_loss" in metrics) == (bc_weight > 0)
        with torch.no_grad():
            features = agent.encode(agent.critic.encoder, agent.acting_view(batch.obs))
            return float((agent.actor(features).mean - target).pow(2).sum(-1).mean())

    assert distance_after(1.0) < 0.5 * distance_after(0.0)


def test_bc_pretraining_fits_the_demo_actions_and_leaves_the_critic_alone(tiny_encoder, batch_factory):
    batch = batch_factory(batch=16)
    batch.action[:] = torch.tensor([0.7, -0.7, 0.7, -0.7])
    agent = agent_with(tiny_encoder)
    critic_before = [p.detach().clone() for p in agent.critic.parameters()]
    losses = [agent.bc_pretrain_step(batch) for _ in range(40)]
    assert losses[-1] < 0.2 * losses[0]
    assert all(torch.equal(a, b) for a, b in zip(critic_before, agent.critic.parameters(), strict=True))


def test_actor_warmup_trains_the_critic_only(tiny_encoder, batch_factory):
    agent = agent_with(tiny_encoder, actor_warmup_updates=4)
    assert "actor_loss" not in agent.update(batch_factory(), step=2)
    assert "actor_loss" in agent.update(batch_factory(), step=4)
