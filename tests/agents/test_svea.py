from __future__ import annotations

import pytest
import torch

import dcct.agents.strong_augment as strong_module
from dcct.agents import SACAgent, SACConfig, SVEAAgent, SVEAConfig
from dcct.data.augment import random_conv
from dcct.data.pixels import to_unit_float
from dcct.errors import DcctError

CROP = 8


def make(tiny_encoder, clean_weight: float, aug_weight: float) -> SVEAAgent:
    torch.manual_seed(0)
    return SVEAAgent(
        tiny_encoder(),
        4,
        CROP,
        "cpu",
        SACConfig(hidden_dim=32),
        SVEAConfig(clean_weight=clean_weight, aug_weight=aug_weight),
    )


def shifted_strong_and_target(agent: SVEAAgent, batch):
    """The weak views, their strong copies cut at the same place, and the target, as `update` makes them."""
    window = agent.draw_window(batch.obs)
    obs = agent.cut_window(batch.obs, window)
    with torch.no_grad():
        target, _ = agent._target_q(agent.augment(batch.next_obs), batch.reward, batch.discount)
    torch.manual_seed(1)
    strong = agent.cut_window(random_conv(batch.obs), window)
    return obs, strong, target


def sac_loss(agent: SVEAAgent, obs, action, target) -> torch.Tensor:
    """The plain SAC critic loss of the same networks on `obs`."""
    return SACAgent._critic_loss(agent, obs, action, target).loss


def test_svea_loss_is_weighted_clean_plus_augmented(tiny_encoder, batch_factory):
    agent = make(tiny_encoder, clean_weight=0.3, aug_weight=0.7)
    batch = batch_factory()
    obs, strong, target = shifted_strong_and_target(agent, batch)

    svea = agent._critic_loss(obs, batch.action, target, strong).loss
    clean_loss = sac_loss(agent, {v: to_unit_float(x) for v, x in obs.items()}, batch.action, target)
    augmented_loss = sac_loss(agent, strong, batch.action, target)
    torch.testing.assert_close(svea, 0.3 * clean_loss + 0.7 * augmented_loss)


def test_zero_aug_weight_gives_the_augmented_branch_no_gradient(tiny_encoder, batch_factory):
    agent = make(tiny_encoder, clean_weight=1.0, aug_weight=0.0)
    batch = batch_factory()
    obs, strong, target = shifted_strong_and_target(agent, batch)

    agent.critic.zero_grad(set_to_none=True)
    agent._critic_loss(obs, batch.action, target, strong).loss.backward()
    svea_grads = [p.grad.clone() for p in agent.critic.parameters()]

    agent.critic.zero_grad(set_to_none=True)
    sac_loss(agent, obs, batch.action, target).backward()
    for svea_grad, p in zip(svea_grads, agent.critic.parameters(), strict=True):
        torch.testing.assert_close(svea_grad, p.grad)


def test_strong_augmentation_acts_once_per_update_on_the_rendered_frames(tiny_encoder, batch_factory, monkeypatch):
    agent = make(tiny_encoder, clean_weight=0.5, aug_weight=0.5)
    batch = batch_factory(batch=8, size=16)
    calls = []
    real = strong_module.random_conv

    def spy(obs, generator=None):
        calls.append({v: x.clone() for v, x in obs.items()})
        return real(obs, generator)

    monkeypatch.setattr(strong_module, "random_conv", spy)
    metrics = agent.update(batch, step=0)  # critic, actor and targets
    assert len(calls) == 1 and "actor_loss" in metrics
    assert all(torch.equal(x, batch.obs[v]) for v, x in calls[0].items()), (
        "conv must act on the rendered frames, before the shift is cut"
    )


def test_the_strong_copy_is_cut_where_the_weak_view_is(tiny_encoder, batch_factory):
    """With a strong augmentation that changes nothing, the loss is (clean + aug weight) x SAC's:
    the strong copy was cut at the weak view's own shift."""
    agent = make(tiny_encoder, clean_weight=0.3, aug_weight=0.7)
    batch = batch_factory(size=16)
    window = agent.draw_window(batch.obs)
    obs = agent.cut_window(batch.obs, window)
    unchanged = agent.cut_window({v: to_unit_float(x) for v, x in batch.obs.items()}, window)
    target = torch.zeros(batch.action.shape[0], 1)
    loss = agent._critic_loss(obs, batch.action, target, unchanged).loss
    torch.testing.assert_close(loss, sac_loss(agent, obs, batch.action, target))


def test_weak_augmentation_is_a_shift_of_the_centre_crop(tiny_encoder, batch_factory):
    agent = make(tiny_encoder, clean_weight=0.5, aug_weight=0.5)
    batch = batch_factory(size=16)
    out = agent.augment(batch.obs)
    assert out["eye_to_hand"].shape[-2:] == (CROP, CROP) and out["eye_to_hand"].dtype == torch.uint8
    # the centre crop of 16 -> 8 spans 4..11; a shift of at most 4 (edge-padded) stays inside the crop
    centre = batch.obs["eye_to_hand"][:, :, 4:12, 4:12]
    in_crop = [set(centre[i].unique().tolist()) for i in range(8)]
    assert all(set(out["eye_to_hand"][i].unique().tolist()) <= in_crop[i] for i in range(8))


def test_svea_config_rejects_bad_weights():
    with pytest.raises(DcctError):
        SVEAConfig(clean_weight=0.0, aug_weight=0.0)
    with pytest.raises(DcctError):
        SVEAConfig(aug_weight=-1.0)
