"""The two actor wirings: FERM's/SVEA's (an own head, every method's) and DrQ-v2's (the critic encoder's output)."""

from __future__ import annotations

import io

import pytest
import torch
from torch import nn

from dcct.agents import SACAgent, SACConfig
from dcct.agents.factory import make_agent
from dcct.errors import DcctError
from dcct.methods import METHODS
from dcct.train.config import preset
from dcct.views import VIEW_CHANNELS

RENDER, CROP, ACTION_DIM = 12, 8, 4
SMALL = SACConfig(hidden_dim=32)


def params(module: nn.Module) -> list[torch.Tensor]:
    return [p.detach().clone() for p in module.parameters()]


def changed(before: list[torch.Tensor], module: nn.Module) -> bool:
    return any(not torch.equal(b, p) for b, p in zip(before, module.parameters(), strict=True))


def own_head_agent(tiny_split_encoder) -> SACAgent:
    torch.manual_seed(0)
    return SACAgent(tiny_split_encoder(), ACTION_DIM, CROP, "cpu", SMALL, actor_own_head=True)


def test_every_pixel_method_wires_the_actor_as_ferms_and_sveas_code():
    assert all(spec.actor_own_head for spec in METHODS.values())


def test_own_head_is_a_fresh_copy_trained_by_the_actor_only(tiny_split_encoder, batch_factory):
    agent = own_head_agent(tiny_split_encoder)
    head, critic_head = agent.actor_head, agent.critic.encoder.head
    assert head is not critic_head
    assert not all(torch.equal(a, b) for a, b in zip(head.parameters(), critic_head.parameters(), strict=True))
    assert {id(p) for p in head.parameters()} <= {
        id(p) for g in agent.actor_optimizer.param_groups for p in g["params"]
    }

    batch = batch_factory()
    head_before = params(head)
    agent.update(batch, step=1)  # critic only
    assert not changed(head_before, head)
    trunk_before = params(agent.critic.encoder)
    grads = []
    real = agent._update_actor_and_alpha

    def spy(actor_features, critic_features, action, is_demo):
        grads.append([None if p.grad is None else p.grad.clone() for p in agent.critic.encoder.parameters()])
        out = real(actor_features, critic_features, action, is_demo)
        grads.append([None if p.grad is None else p.grad.clone() for p in agent.critic.encoder.parameters()])
        assert actor_features.requires_grad and not critic_features.requires_grad
        return out

    agent._update_actor_and_alpha = spy
    agent.update(batch, step=2)
    assert changed(head_before, head), "the actor step should train the actor's head"
    before, after = grads
    assert all((a is None and b is None) or torch.equal(a, b) for a, b in zip(before, after, strict=True)), (
        "the actor loss must not reach the critic's encoder"
    )
    assert changed(trunk_before, agent.critic.encoder)  # by the critic step


def test_own_head_acts_and_round_trips(tiny_split_encoder, batch_factory):
    agent = own_head_agent(tiny_split_encoder)
    agent.update(batch_factory(), step=0)
    obs = {v: torch.randint(0, 256, (3, 12, 12), dtype=torch.uint8).numpy() for v in agent.views}
    saved = io.BytesIO()
    torch.save(agent.state_dict(), saved)
    saved.seek(0)
    clone = own_head_agent(tiny_split_encoder)
    clone.load_state_dict(torch.load(saved))
    assert (agent.act(obs, eval_mode=True) == clone.act(obs, eval_mode=True)).all()
    plain = SACAgent(tiny_split_encoder(), ACTION_DIM, CROP, "cpu", SMALL)
    saved.seek(0)
    with pytest.raises(DcctError, match="own head"):
        plain.load_state_dict(torch.load(saved))


def test_own_head_needs_a_split_encoder(tiny_encoder):
    with pytest.raises(DcctError, match="trunk/head"):
        SACAgent(tiny_encoder(), ACTION_DIM, CROP, "cpu", SMALL, actor_own_head=True)


@pytest.mark.parametrize("method", ["dcct", "dcct-2view", "ferm", "svea-cnn", "svea-vit"])
def test_make_agent_gives_each_method_its_own_head(method):
    config = preset("cpu", "reach", method)
    assert config.actor_own_head is True
    agent = make_agent(
        METHODS[method], obs_image_size=56, crop_size=48, action_dim=ACTION_DIM, sac_config=SMALL, actor_own_head=True
    )
    assert agent.actor_head is not None


def test_the_wiring_can_be_overridden_per_run_for_the_wiring_comparison():
    assert make_agent(METHODS["dcct"], 56, 48, ACTION_DIM, sac_config=SMALL, actor_own_head=False).actor_head is None
    assert make_agent(METHODS["ferm"], 56, 48, ACTION_DIM, sac_config=SMALL, actor_own_head=False).actor_head is None


def test_late_fusion_splits_into_the_streams_and_the_fusion_head():
    """dcct's encoder is a trunk (streams, pooled) and a head (the fusion's Linear -> LayerNorm), and the
    head is the fusion's own layers, so saved parameter names do not move."""
    torch.manual_seed(0)
    agent = make_agent(METHODS["dcct"], 56, 48, ACTION_DIM, sac_config=SMALL, actor_own_head=True)
    encoder = agent.critic.encoder
    obs = {v: torch.randint(0, 256, (2, VIEW_CHANNELS[v], 48, 48), dtype=torch.uint8) for v in agent.views}
    torch.testing.assert_close(encoder.head(encoder.trunk(obs)), encoder(obs))
    assert {id(p) for p in encoder.head.parameters()} == {id(p) for p in encoder.fusion.parameters()}
    assert not any(k.startswith("head.") for k in encoder.state_dict())
    actor_features, critic_features = agent.actor_and_critic_features(obs)
    assert actor_features.requires_grad and not critic_features.requires_grad
    assert not torch.allclose(actor_features, critic_features), "the actor's head is freshly initialised"


def test_acting_with_its_own_head_runs_no_critic_head(tiny_split_encoder):
    agent = own_head_agent(tiny_split_encoder)
    calls = []
    agent.critic.encoder.head.register_forward_hook(lambda *_: calls.append("critic head"))
    obs = {v: torch.randint(0, 256, (VIEW_CHANNELS[v], RENDER, RENDER), dtype=torch.uint8).numpy() for v in agent.views}
    agent.act(obs, eval_mode=True)
    agent.act(obs, eval_mode=False)
    assert calls == [], "acting computed the critic's head, which it never uses"
