"""Strong augmentation in SVEA's scheme for any pixel method: the kinds, the overlay, the mix, the
saliency view made again, and the agent's use of them."""

from __future__ import annotations

import pytest
import torch

from dcct.agents import SACAgent, SACConfig
from dcct.agents.factory import make_agent
from dcct.agents.strong_augment import StrongAugmentation, SVEAConfig, parse_strong
from dcct.data.augment import random_conv, random_overlay
from dcct.data.overlay_images import PHOTOGRAPHS, photograph_bank
from dcct.data.pixels import to_unit_float
from dcct.data.saliency_torch import spectral_residual
from dcct.errors import DcctError
from dcct.methods import METHODS
from dcct.views import ALL_VIEWS


@pytest.mark.parametrize(
    ("text", "kinds"),
    [("none", ()), ("conv", ("conv",)), ("overlay", ("overlay",)), ("overlay, conv", ("conv", "overlay"))],
)
def test_kinds_parse_to_canonical_order(text, kinds):
    assert parse_strong(text) == kinds


@pytest.mark.parametrize(("text", "message"), [("jitter", "unknown strong"), ("conv,conv", "twice"), ("", "unknown")])
def test_bad_kinds_are_refused_by_name(text, message):
    with pytest.raises(DcctError, match=message):
        parse_strong(text)


def test_the_method_decides_when_strong_is_unset():
    assert SVEAConfig().strong_kinds(svea_method=True) == ("conv",)
    assert SVEAConfig().strong_kinds(svea_method=False) == ()
    assert SVEAConfig(strong="overlay").strong_kinds(svea_method=True) == ("overlay",)


def test_the_photograph_bank_holds_every_photograph_at_twice_the_frame():
    bank = photograph_bank(16)
    assert bank.shape == (len(PHOTOGRAPHS), 3, 32, 32) and bank.dtype == torch.uint8
    assert len({tuple(b.flatten()[:64].tolist()) for b in bank}) == len(PHOTOGRAPHS)  # all different


def test_overlay_blends_one_window_of_a_photograph_into_the_rgb_views(batch_factory):
    bank = torch.randint(0, 256, (3, 3, 12, 12), dtype=torch.uint8, generator=torch.Generator().manual_seed(0))
    batch = batch_factory(views=ALL_VIEWS, size=8, batch=16)
    out = random_overlay(batch.obs, bank, alpha=0.5, generator=torch.Generator().manual_seed(1))
    torch.testing.assert_close(out["saliency"], to_unit_float(batch.obs["saliency"]))
    photo = (2 * out["eye_to_hand"] - to_unit_float(batch.obs["eye_to_hand"])) * 255  # the photograph's part
    windows = bank.float().unfold(2, 8, 1).unfold(3, 8, 1).permute(0, 2, 3, 1, 4, 5).reshape(-1, 3, 8, 8)
    candidates = torch.cat([windows, windows.flip(-1)])
    for sample in photo:
        assert (candidates - sample).abs().amax(dim=(1, 2, 3)).min() < 1e-3, "not a window of a photograph"
    photo_in_hand = (2 * out["eye_in_hand"] - to_unit_float(batch.obs["eye_in_hand"])) * 255
    torch.testing.assert_close(photo_in_hand, photo, atol=1e-3, rtol=0)  # the same window for every RGB view


def test_a_mix_gives_each_sample_one_kind_and_both_occur(batch_factory):
    batch = batch_factory(size=16, batch=64)
    augment = StrongAugmentation(("conv", "overlay"), 16, generator=torch.Generator().manual_seed(3))
    out = augment(batch.obs)
    replay = torch.Generator().manual_seed(3)
    conv = random_conv(batch.obs, replay)
    overlay = random_overlay(batch.obs, augment.photographs, 0.5, replay)
    is_conv = [torch.equal(out["eye_to_hand"][i], conv["eye_to_hand"][i]) for i in range(64)]
    is_overlay = [torch.equal(out["eye_to_hand"][i], overlay["eye_to_hand"][i]) for i in range(64)]
    assert all(c != o for c, o in zip(is_conv, is_overlay, strict=True))
    assert 10 < sum(is_conv) < 54


def test_the_saliency_view_is_made_again_from_the_augmented_frame(batch_factory):
    batch = batch_factory(views=ALL_VIEWS, size=16, batch=4)
    made_again = StrongAugmentation(("conv",), 16, recompute_saliency=True, generator=torch.Generator().manual_seed(0))
    out = made_again(batch.obs)
    torch.testing.assert_close(out["saliency"], spectral_residual(out["eye_to_hand"]))
    assert not torch.allclose(out["saliency"], to_unit_float(batch.obs["saliency"]))
    kept = StrongAugmentation(("conv",), 16, recompute_saliency=False)(batch.obs)
    torch.testing.assert_close(kept["saliency"], to_unit_float(batch.obs["saliency"]))


def test_a_strong_copy_is_cut_where_the_crop_is(tiny_encoder, batch_factory):
    """dcct's weak augmentation is a random crop: with a strong augmentation that changes nothing,
    the loss is (clean + aug weight) x SAC's, so the copy was cut at the crop's own window."""
    torch.manual_seed(0)
    agent = SACAgent(tiny_encoder(), 4, 8, "cpu", SACConfig(hidden_dim=32), svea=SVEAConfig(0.3, 0.7))
    batch = batch_factory(size=12)
    window = agent.draw_window(batch.obs)
    obs = agent.cut_window(batch.obs, window)
    unchanged = agent.cut_window({v: to_unit_float(x) for v, x in batch.obs.items()}, window)
    target = torch.zeros(8, 1)
    loss = agent._critic_loss(obs, batch.action, target, unchanged).loss
    torch.testing.assert_close(loss, SACAgent._critic_loss(agent, obs, batch.action, target).loss)


def test_the_factory_gives_dcct_the_strong_augmentation_it_names(batch_factory):
    sac = SACConfig(hidden_dim=32, batch_size=4)
    plain = make_agent(METHODS["dcct"], 64, 56, 4, sac_config=sac, actor_own_head=True)
    aug = make_agent(
        METHODS["dcct"], 64, 56, 4, sac_config=sac, svea_config=SVEAConfig(strong="overlay"), actor_own_head=True
    )
    svea = make_agent(METHODS["svea-cnn"], 64, 56, 4, sac_config=sac, actor_own_head=True)
    assert plain.strong is None
    assert aug.strong is not None and aug.strong.kinds == ("overlay",) and aug.strong.recompute_saliency
    assert svea.strong is not None and svea.strong.kinds == ("conv",)
    metrics = aug.update(batch_factory(views=ALL_VIEWS, size=64, batch=4), step=0)
    assert all(torch.isfinite(torch.tensor(v)) for v in metrics.values())
    with pytest.raises(DcctError, match="SVEA because of its strong"):
        make_agent(METHODS["svea-cnn"], 64, 56, 4, svea_config=SVEAConfig(strong="none"), actor_own_head=True)
