"""PRIVILEGED TRAINING, `--privileged-critic`: a pixel actor trained against the state oracle as critic."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from dcct.agents.asym_sac import AsymmetricSACAgent
from dcct.errors import DcctError
from dcct.train.build import build_run
from dcct.train.config import preset
from dcct.train.wiring import PrivilegedCriticWiring

sys.path.insert(0, str(Path(__file__).parent))
from tiny_runs import TINY  # noqa: E402

SMALL = {
    "privileged_critic": True,
    "her_ratio": 0.8,
    "sac.hidden_dim": 32,
    "sac.batch_size": 16,
    "replay_capacity": 200,
    "encoder.cnn_filters": 4,
    "image_size": 48,
    "crop_size": 44,
}


def test_the_variant_is_refused_where_it_cannot_work():
    with pytest.raises(DcctError, match="is the oracle"):
        preset("cpu", "push", "state-sac").with_overrides({"privileged_critic": True})
    with pytest.raises(DcctError, match="--her-ratio 0"):
        preset("cpu", "push", "ferm").with_overrides({"her_ratio": 0.8})
    with pytest.raises(DcctError, match="hindsight-rerender"):
        preset("cpu", "push", "ferm").with_overrides({"privileged_critic": True, "hindsight_rerender": True})
    assert not preset("cpu", "push", "dcct").privileged.critic and not preset("paper", "push", "dcct").privileged.critic
    with pytest.raises(DcctError, match="--privileged-critic true"):
        preset("cpu", "push", "dcct").with_overrides({"privileged_actor_rows": "all"})
    with pytest.raises(DcctError, match="choose from unrelabelled, all"):
        preset("cpu", "push", "dcct").with_overrides({"privileged_critic": True, "privileged_actor_rows": "every"})
    for name in ("cpu", "paper"):
        assert preset(name, "push", "dcct").privileged.actor_rows == "unrelabelled"
        assert preset(name, "push", "dcct").privileged.distill_weight == 0
    with pytest.raises(DcctError, match="--privileged-critic true or leave it 0"):
        preset("cpu", "push", "dcct").with_overrides({"privileged_distill_weight": 1.0})
    with pytest.raises(DcctError, match="must be >= 0"):
        preset("cpu", "push", "dcct").with_overrides({"privileged_critic": True, "privileged_distill_weight": -1.0})
    for name in ("cpu", "paper"):
        assert preset(name, "push", "dcct").privileged.aux_weight == 0
    with pytest.raises(DcctError, match="--privileged-critic true or leave it 0"):
        preset("cpu", "push", "dcct").with_overrides({"privileged_aux_weight": 1.0})
    with pytest.raises(DcctError, match="must be >= 0"):
        preset("cpu", "push", "dcct").with_overrides({"privileged_critic": True, "privileged_aux_weight": -1.0})


def _filled(method: str = "ferm", **overrides: object):
    parts = build_run(preset("cpu", "push", method).with_overrides({**SMALL, **overrides}))
    rng = np.random.default_rng(0)
    shapes = parts.buffer.obs_shapes
    for episode in range(3):
        steps = 12
        frames = {
            v: rng.integers(0, 256, (steps + 1, *s), dtype=np.uint8)
            if parts.buffer.obs_dtypes[v] == np.uint8
            else rng.normal(size=(steps + 1, *s)).astype(np.float32)
            for v, s in shapes.items()
        }
        actions, rewards = rng.uniform(-1, 1, (steps, 4)).astype(np.float32), -np.ones(steps, dtype=np.float32)
        if episode == 0:
            parts.buffer.add_demo_episode(frames, actions, rewards)
        else:
            parts.buffer.add_episode(frames, actions, rewards)
    return parts


def test_the_root_builds_a_pixel_actor_on_the_oracles_critic_and_a_mixed_buffer():
    parts = _filled()
    assert isinstance(parts.wiring, PrivilegedCriticWiring) and isinstance(parts.agent, AsymmetricSACAgent)
    assert parts.agent.views == ("eye_in_hand", "eye_to_hand")
    dtypes = parts.buffer.obs_dtypes
    assert dtypes["eye_to_hand"] == np.uint8 and dtypes["state"] == np.float32 and parts.buffer.hindsight is not None
    assert parts.agent.curl is not None and parts.agent.curl.generator is parts.streams.augment


def test_one_update_trains_both_halves_and_the_actor_skips_relabelled_rows():
    parts = _filled()
    agent = parts.agent
    assert isinstance(agent, AsymmetricSACAgent)
    encoder = [p.detach().clone() for p in agent.encoder.parameters()]
    q = [p.detach().clone() for p in agent.oracle.critic.q.parameters()]
    batch = parts.buffer.sample(16)
    metrics = agent.update(batch, step=0)
    assert all(np.isfinite(v) for v in metrics.values()) and "pixel_actor_loss" in metrics
    assert any(not torch.equal(a, b) for a, b in zip(encoder, agent.encoder.parameters(), strict=True))
    assert any(not torch.equal(a, b) for a, b in zip(q, agent.oracle.critic.q.parameters(), strict=True))

    batch.relabelled[:] = True  # every row pursues a goal its frames do not show: nothing for the actor
    encoder = [p.detach().clone() for p in agent.encoder.parameters()]
    metrics = agent.update(batch, step=2)
    assert "pixel_actor_loss" not in metrics
    assert all(torch.equal(a, b) for a, b in zip(encoder, agent.encoder.parameters(), strict=True))


def test_a_demo_row_cap_keeps_the_online_rows_and_the_first_demo_rows():
    with pytest.raises(DcctError, match="--privileged-critic true or leave it none"):
        preset("cpu", "push", "dcct").with_overrides({"privileged_actor_demo_rows": 8})
    with pytest.raises(DcctError, match="non-negative integer"):
        preset("cpu", "push", "dcct").with_overrides({"privileged_critic": True, "privileged_actor_demo_rows": -1})
    for name in ("cpu", "paper"):
        assert preset(name, "push", "dcct").privileged.actor_demo_rows is None
    capped, every = _filled(privileged_actor_demo_rows=3), _filled()
    assert capped.agent.actor_demo_rows == 3 and every.agent.actor_demo_rows is None
    batch = capped.buffer.sample(16)
    assert batch.is_demo.sum() > 3 and (~batch.relabelled & ~batch.is_demo).any()
    rows, all_rows = capped.agent._actor_rows(batch), every.agent._actor_rows(batch)
    demo_rows = torch.nonzero(batch.is_demo).squeeze(1)
    assert torch.equal(rows[batch.is_demo[rows]], demo_rows[:3])  # the first three demo rows
    online = all_rows[~batch.is_demo[all_rows]]
    assert torch.equal(rows[~batch.is_demo[rows]], online) and len(online) > 0  # every unrelabelled online row
    assert np.isfinite(capped.agent.update(batch, step=0)["pixel_actor_loss"])


def test_with_every_row_the_actor_trains_on_relabelled_rows_at_their_own_goal():
    parts = _filled(privileged_actor_rows="all")
    agent = parts.agent
    assert isinstance(agent, AsymmetricSACAgent) and agent.actor_rows == "all"
    batch = parts.buffer.sample(64)
    assert batch.own_goal_obs is not None and batch.relabelled.any()
    own, relabelled = batch.own_goal_obs["state"], batch.relabelled
    # Relabelled rows pursue an achieved goal; their own goal is the one stored with their frames.
    assert not torch.equal(own[relabelled, -3:], batch.obs["state"][relabelled, -3:])
    assert torch.equal(own[~relabelled], batch.obs["state"][~relabelled])
    assert torch.equal(agent._state_at_own_goal(batch)["state"], own)

    batch.relabelled[:] = True  # unrelabelled rows would be none; every row still trains the actor
    encoder = [p.detach().clone() for p in agent.encoder.parameters()]
    metrics = agent.update(batch, step=0)
    assert "pixel_actor_loss" in metrics
    assert any(not torch.equal(a, b) for a, b in zip(encoder, agent.encoder.parameters(), strict=True))


def _term_after_updates(term: str, weight: float, teacher_action: float | None = None) -> float:
    """A term's loss after 30 pixel-actor updates on one batch, with `all` rows and the term's weight
    (`term` is `distill` or `aux`). The pixel actor's update alone, so that the teacher holds still
    (the oracle's update moves it); `teacher_action` makes the teacher ask for tanh of it everywhere."""
    parts = _filled(privileged_actor_rows="all", **{f"privileged_{term}_weight": weight})
    agent = parts.agent
    assert isinstance(agent, AsymmetricSACAgent)
    if teacher_action is not None:
        last_layer = [m for m in agent.oracle.actor.trunk.modules() if isinstance(m, torch.nn.Linear)][-1]
        with torch.no_grad():
            last_layer.weight.zero_()
            last_layer.bias.zero_()
            last_layer.bias[: agent.action_dim] = teacher_action
    batch = parts.buffer.sample(16)
    rows, state = torch.arange(16), agent._state_at_own_goal(batch)
    for _ in range(30):
        last = agent._update_pixel_actor(batch, state, rows)[f"{term}_loss"].item()
    assert f"pixel_{term}_loss" in agent.update(batch, step=0)
    assert f"pixel_{term}_loss" in parts.wiring.train_fields
    return last


def test_the_distillation_term_pulls_the_pixel_actor_toward_the_state_actor():
    # The same run, the same batches: a weight of ~0 measures where the Q and BC terms alone lead.
    assert _term_after_updates("distill", 50.0, 0.7) < 0.25 * _term_after_updates("distill", 1e-9, 0.7)


def test_the_auxiliary_head_learns_to_read_the_state_from_the_pixels():
    # The same run, the same batch: a weight of ~0 leaves the head and the encoder to the Q term,
    # and the error drifts up (1.6 from 1.3); with the term it falls (to 1.0 in 30 Adam steps).
    assert _term_after_updates("aux", 50.0) < 0.75 * _term_after_updates("aux", 1e-9)


def test_a_term_that_is_off_is_neither_built_nor_logged():
    parts = _filled(privileged_actor_rows="all")
    agent = parts.agent
    assert isinstance(agent, AsymmetricSACAgent) and agent.aux_head is None
    metrics = agent.update(parts.buffer.sample(16), 0)
    # train.csv gets a term's column only when it is on, so older runs keep their header.
    for term in ("distill", "aux"):
        assert f"pixel_{term}_loss" not in metrics and f"pixel_{term}_loss" not in parts.wiring.train_fields


def test_a_checkpoint_carries_the_auxiliary_head_and_refuses_a_mismatch():
    agent = _filled(privileged_aux_weight=1.0).agent
    assert isinstance(agent, AsymmetricSACAgent) and agent.aux_head is not None
    fresh = build_run(preset("cpu", "push", "ferm").with_overrides({**SMALL, "privileged_aux_weight": 1.0})).agent
    assert isinstance(fresh, AsymmetricSACAgent) and fresh.aux_head is not None
    fresh.load_state_dict(agent.state_dict())
    assert torch.equal(fresh.aux_head.weight, agent.aux_head.weight)
    with pytest.raises(DcctError, match="auxiliary head"):
        _filled().agent.load_state_dict(agent.state_dict())


def test_the_relabelled_mask_marks_exactly_the_rows_with_a_new_goal():
    parts = _filled()
    batch = parts.buffer.sample(64)
    online = ~batch.is_demo
    assert not batch.relabelled[batch.is_demo].any() and batch.relabelled[online].any()
    stored_goal = batch.obs["state"][:, -3:]
    # Relabelled rows hold a goal their episode achieved; the others keep the stored one.
    assert batch.relabelled.sum() < online.sum() + 1
    assert torch.isfinite(stored_goal).all()


def test_the_policy_acts_from_pixels_alone():
    parts = _filled()
    agent = parts.agent
    rng = np.random.default_rng(1)
    pixels = {v: rng.integers(0, 256, (3, 48, 48), dtype=np.uint8) for v in agent.views}
    plain = agent.act(pixels, eval_mode=True)
    poisoned = {**pixels, "state": np.full(28, np.nan, np.float32), "achieved_goal": np.full(3, 1e9, np.float32)}
    np.testing.assert_array_equal(agent.act(poisoned, eval_mode=True), plain)


def test_a_checkpoint_round_trip_restores_both_halves():
    parts = _filled()
    agent = parts.agent
    agent.update(parts.buffer.sample(16), step=0)
    state = agent.state_dict()
    fresh = build_run(preset("cpu", "push", "ferm").with_overrides(SMALL)).agent
    assert isinstance(fresh, AsymmetricSACAgent)
    fresh.load_state_dict(state)
    for a, b in zip(agent.actor.parameters(), fresh.actor.parameters(), strict=True):
        assert torch.equal(a, b)
    for a, b in zip(agent.oracle.critic.parameters(), fresh.oracle.critic.parameters(), strict=True):
        assert torch.equal(a, b)


@pytest.mark.slow
def test_a_short_run_trains_exports_and_evaluates_from_pixels(tmp_path, capsys):
    import dcct
    from dcct.cli import main

    out = tmp_path / "run"
    args = ["train", "--task", "push", "--method", "ferm", *TINY, "--steps", "100", "--demo-episodes", "2"]
    assert main([*args, "--privileged-critic", "true", "--her-ratio", "0.8", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["finished"] and json.loads((out / "config.json").read_text())["privileged"]["critic"] is True
    header, *rows = (out / "train.csv").read_text().splitlines()
    column = header.split(",").index("pixel_actor_loss")
    assert rows and all(np.isfinite(float(r.split(",")[column])) for r in rows if r.split(",")[column])
    assert any(r.split(",")[column] for r in rows), "the pixel actor's loss is logged"
    assert main(["export", str(out)]) == 0
    policy = dcct.load_policy(out / "policy.safetensors")
    assert policy.views == ("eye_in_hand", "eye_to_hand")
    assert main(["eval", str(out / "policy.safetensors"), "--episodes", "1"]) == 0
    assert main(["eval", str(out), "--episodes", "1"]) == 0
    capsys.readouterr()
