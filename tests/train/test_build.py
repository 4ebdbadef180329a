"""`build_run` and `build_policy`: the one place a run's config becomes its parts."""

from __future__ import annotations

import numpy as np
import pytest

from dcct.agents.state_sac import StateSACAgent
from dcct.agents.svea import SVEAAgent
from dcct.train.build import build_policy, build_run
from dcct.train.config import preset
from dcct.train.wiring import PixelWiring, StateWiring

SMALL = {"sac.hidden_dim": 32, "replay_capacity": 100}


def test_a_pixel_config_builds_its_method_with_the_configured_encoder_and_wiring():
    config = preset("cpu", "reach", "dcct").with_overrides({**SMALL, "encoder.transformer.embed_dim": 16})
    parts = build_run(config)
    assert isinstance(parts.wiring, PixelWiring) and parts.method.name == "dcct"
    agent = parts.agent
    assert agent.actor_head is not None and agent.curl is not None
    assert agent.critic.encoder.streams["eye_to_hand"].transformer.norm.normalized_shape == (16,)
    assert parts.buffer.obs_shapes == {
        v: (c, 64, 64) for v, c in (("eye_in_hand", 3), ("eye_to_hand", 3), ("saliency", 1))
    }
    assert build_run(config.with_overrides({"actor_own_head": False})).agent.actor_head is None


def test_the_agent_gets_the_runs_augmentation_stream_at_construction():
    parts = build_run(preset("cpu", "reach", "ferm").with_overrides({**SMALL, "encoder.cnn_filters": 4}))
    assert parts.agent.augment_generator is parts.streams.augment
    assert parts.agent.curl is not None and parts.agent.curl.generator is parts.streams.augment


@pytest.mark.parametrize("method", ["svea-cnn", "svea-vit"])
def test_methods_that_do_not_pretrain_build_no_curl_module_as_training_builds_them(method):
    """Through the root, as `dcct train` builds it (the preset passes a CURL config to every method)."""
    parts = build_run(preset("cpu", "reach", method).with_overrides(SMALL))
    assert isinstance(parts.agent, SVEAAgent) and parts.agent.curl is None
    assert parts.agent.state_dict()["curl"] is None


def test_the_state_oracle_builds_the_state_agent_and_a_float_buffer_with_hindsight():
    parts = build_run(preset("cpu", "push", "state-sac").with_overrides(SMALL))
    assert isinstance(parts.wiring, StateWiring) and not parts.wiring.renders
    assert isinstance(parts.agent, StateSACAgent) and parts.agent.curl is None
    assert parts.buffer.obs_dtypes["state"] == np.float32 and parts.buffer.hindsight is not None


def test_the_replay_slot_size_counts_the_observation_dtype():
    state = build_run(preset("cpu", "push", "state-sac").with_overrides(SMALL)).buffer
    # 28 + 3 float32 numbers, then action (4 float32), reward, not_done and the valid flag
    assert state.bytes_per_slot == 4 * (28 + 3) + 4 * 4 + 4 + 4 + 1
    pixels = build_run(preset("cpu", "reach", "ferm").with_overrides({**SMALL, "encoder.cnn_filters": 4})).buffer
    assert pixels.bytes_per_slot == (3 + 3) * 64 * 64 + 4 * 4 + 4 + 4 + 1


def test_building_a_policy_changes_no_global_state():
    import torch

    torch.set_num_threads(2)
    torch.manual_seed(5)
    before = torch.rand(1)
    torch.manual_seed(5)
    agent, wiring = build_policy(preset("cpu", "reach", "state-sac").with_overrides(SMALL))
    assert torch.get_num_threads() == 2 and isinstance(wiring, StateWiring)
    assert isinstance(agent, StateSACAgent)
    # Building the networks draws from torch's stream, but nothing re-seeds it.
    assert not torch.equal(torch.rand(1), before)


@pytest.mark.parametrize("method", ["dcct", "ferm"])
def test_an_unset_actor_wiring_builds_the_methods_own_head(method):
    """`actor_own_head` None (a config made outside a preset) means the method's own wiring, which
    for every pixel method is the actor's own head; it once became False through bool(None)."""
    config = preset("cpu", "reach", method).with_overrides({"actor_own_head": None})
    assert config.actor_own_head is None and config.spec.actor_own_head is True
    agent, _ = build_policy(config)
    assert agent.actor_head is not None
    assert build_policy(config.with_overrides({"actor_own_head": False}))[0].actor_head is None
