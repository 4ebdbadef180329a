"""`agent_for`: the one place a run's config becomes an agent (training and loading alike)."""

from __future__ import annotations

from dcct.agents.state_sac import StateSACAgent
from dcct.agents.svea import SVEAAgent
from dcct.train.agent import agent_for
from dcct.train.config import preset


def test_a_pixel_config_builds_its_method_with_the_configured_encoder_and_wiring():
    config = preset("cpu", "reach", "dcct").with_overrides({"encoder.transformer.embed_dim": 16, "sac.hidden_dim": 32})
    agent = agent_for(config, 4, "cpu")
    assert agent.actor_head is not None and agent.curl is not None
    assert agent.critic.encoder.streams["eye_to_hand"].transformer.norm.normalized_shape == (16,)
    assert agent_for(config.with_overrides({"actor_own_head": False}), 4, "cpu").actor_head is None
    svea = agent_for(preset("cpu", "reach", "svea-cnn").with_overrides({"sac.hidden_dim": 32}), 4, "cpu")
    assert isinstance(svea, SVEAAgent) and svea.actor_head is not None


def test_the_state_oracle_config_builds_the_state_agent():
    agent = agent_for(preset("cpu", "push", "state-sac"), 4, "cpu")
    assert isinstance(agent, StateSACAgent) and agent.curl is None
