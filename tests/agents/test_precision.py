"""bf16 autocast and torch.compile, the two execution options of the agents: they run, learn and keep checkpoints."""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch

from dcct.agents import SACAgent, SACConfig
from dcct.agents.precision import encode
from dcct.errors import DcctError

CROP, ACTION_DIM = 8, 4  # as the tiny encoder and batches of conftest.py
SMALL = SACConfig(batch_size=8, hidden_dim=16)


def test_bf16_update_trains_with_fp32_heads_and_optimizer_state(tiny_encoder, batch_factory):
    random_batch = batch_factory
    agent = SACAgent(tiny_encoder(), ACTION_DIM, CROP, config=dataclasses.replace(SMALL, precision="bf16"))
    before = [p.detach().clone() for p in agent.critic.encoder.parameters()]
    for step in range(4):
        metrics = agent.update(random_batch(seed=step), step)
    assert all(math.isfinite(v) for v in metrics.values())
    assert any(not torch.equal(b, p) for b, p in zip(before, agent.critic.encoder.parameters(), strict=True))
    assert all(p.dtype == torch.float32 for p in agent.critic.parameters())  # weights stay fp32
    features = agent.encode(agent.critic.encoder, {v: x[:, :, :CROP, :CROP] for v, x in random_batch().obs.items()})
    assert features.dtype == torch.float32


def test_bf16_features_are_close_to_fp32_ones(tiny_encoder, batch_factory):
    obs = {v: x[:, :, :CROP, :CROP] for v, x in batch_factory().obs.items()}
    encoder = tiny_encoder()
    fp32 = encode(encoder, obs, torch.device("cpu"), "fp32")
    bf16 = encode(encoder, obs, torch.device("cpu"), "bf16")
    assert not torch.equal(fp32, bf16)  # autocast really ran in bf16
    torch.testing.assert_close(bf16, fp32, atol=0.1, rtol=0.05)


def test_unknown_precision_is_refused():
    with pytest.raises(DcctError, match="unknown SAC precision 'fp16'"):
        SACConfig(precision="fp16")


@pytest.mark.slow
def test_compiled_encoder_updates_and_keeps_checkpoint_names(tiny_encoder, batch_factory):
    plain = SACAgent(tiny_encoder(), ACTION_DIM, CROP, config=SMALL)
    compiled = SACAgent(tiny_encoder(), ACTION_DIM, CROP, config=dataclasses.replace(SMALL, compile=True))
    for step in range(2):
        metrics = compiled.update(batch_factory(seed=step), step)
    assert all(math.isfinite(v) for v in metrics.values())
    assert compiled.state_dict()["critic"].keys() == plain.state_dict()["critic"].keys()
    plain.load_state_dict(compiled.state_dict())  # a compiled run's checkpoint loads into a plain agent
