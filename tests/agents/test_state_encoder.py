"""The state oracle's input standardisation."""

from __future__ import annotations

import torch

from dcct.agents.state_sac import CLIP, MIN_STD, StateEncoder, make_state_agent
from dcct.envs.tasks import STATE_VIEW, state_dim


def test_fit_standardises_and_floors_flat_dimensions():
    g = torch.Generator().manual_seed(0)
    states = torch.randn(500, 4, generator=g) * torch.tensor([0.05, 2.0, 0.0, 1.0]) + torch.tensor(
        [1.3, -1.0, 0.7, 0.0]
    )
    encoder = StateEncoder(4)
    torch.testing.assert_close(encoder({STATE_VIEW: states}), states.clamp(-CLIP, CLIP))  # identity before fit
    encoder.fit(states)
    out = encoder({STATE_VIEW: states})
    torch.testing.assert_close(out[:, [0, 1, 3]].mean(0), torch.zeros(3), atol=1e-4, rtol=0)
    torch.testing.assert_close(out[:, [0, 1, 3]].std(0), torch.ones(3), atol=1e-3, rtol=0)
    assert encoder.scale[2] == MIN_STD and out[:, 2].abs().max() < 1e-4  # a constant dimension stays at 0
    far = encoder({STATE_VIEW: torch.full((1, 4), 100.0)})
    assert far.abs().max() == CLIP


def test_the_agent_fits_both_encoders_and_checkpoints_carry_the_statistics():
    dim = state_dim("push")
    states = torch.randn(200, dim) + 3.0
    agent = make_state_agent("push")
    agent.fit_normalisation(states)
    for encoder in (agent.critic.encoder, agent.critic_target.encoder):
        torch.testing.assert_close(encoder.offset, states.mean(0))
    clone = make_state_agent("push")
    clone.load_state_dict(agent.state_dict())
    torch.testing.assert_close(clone.critic.encoder.scale, agent.critic.encoder.scale)
