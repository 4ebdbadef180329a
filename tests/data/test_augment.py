from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

from dcct.data.augment import center_crop, crop_at, crop_offsets, random_conv, random_crop, random_shift
from dcct.errors import DcctError


def three_views(batch: int = 6, size: int = 10, seed: int = 0) -> dict[str, torch.Tensor]:
    """Views whose saliency is the first channel of eye_to_hand, so aligned crops stay equal."""
    g = torch.Generator().manual_seed(seed)
    eye_to_hand = torch.randint(0, 256, (batch, 3, size, size), generator=g, dtype=torch.uint8)
    return {
        "eye_in_hand": torch.randint(0, 256, (batch, 3, size, size), generator=g, dtype=torch.uint8),
        "eye_to_hand": eye_to_hand,
        "saliency": eye_to_hand[:, :1].clone(),
    }


def test_crop_at_cuts_the_slice_it_claims():
    obs = three_views()
    top, left = crop_offsets(6, (10, 10), 7, generator=torch.Generator().manual_seed(1))
    out = crop_at(obs, top, left, 7)
    for view, x in obs.items():
        assert out[view].dtype == torch.uint8 and out[view].shape == (6, x.shape[1], 7, 7)
        for i in range(6):
            t, le = int(top[i]), int(left[i])
            assert torch.equal(out[view][i], x[i, :, t : t + 7, le : le + 7])


def test_random_crop_keeps_saliency_aligned_with_eye_to_hand():
    obs = three_views(batch=32)
    out = random_crop(obs, 6)
    assert torch.equal(out["saliency"][:, 0], out["eye_to_hand"][:, 0])
    assert all(x.dtype == torch.uint8 and x.shape[-2:] == (6, 6) for x in out.values())


def test_random_crop_differs_between_samples_and_follows_the_generator():
    obs = {"eye_to_hand": torch.arange(100, dtype=torch.uint8).reshape(1, 1, 10, 10).repeat(64, 3, 1, 1)}
    a = random_crop(obs, 5, torch.Generator().manual_seed(3))
    b = random_crop(obs, 5, torch.Generator().manual_seed(3))
    assert torch.equal(a["eye_to_hand"], b["eye_to_hand"])
    corners = a["eye_to_hand"][:, 0, 0, 0]  # value 10 * top + left
    assert len(corners.unique()) > 5


def test_crop_offsets_reach_every_position_including_the_last():
    top, left = crop_offsets(2000, (6, 9), 4, generator=torch.Generator().manual_seed(0))
    assert set(top.tolist()) == {0, 1, 2} and set(left.tolist()) == set(range(6))


def test_center_crop_is_the_centre():
    x = torch.arange(100, dtype=torch.uint8).reshape(1, 1, 10, 10)
    out = center_crop({"saliency": x}, 6)["saliency"]
    assert torch.equal(out, x[:, :, 2:8, 2:8])
    assert torch.equal(center_crop({"saliency": x}, 10)["saliency"], x)


def test_crops_reject_bad_sizes():
    with pytest.raises(DcctError, match="crop size"):
        random_crop(three_views(), 11)
    with pytest.raises(DcctError, match="same size"):
        random_crop({"eye_in_hand": torch.zeros(2, 3, 10, 10), "eye_to_hand": torch.zeros(2, 3, 12, 12)}, 8)


def test_random_shift_is_an_edge_padded_window_shared_by_views():
    obs = three_views(batch=16, size=8)
    out = random_shift(obs, pad=2)
    for view, x in obs.items():
        assert out[view].shape == x.shape and out[view].dtype == torch.uint8
    padded = F.pad(obs["eye_to_hand"].float(), (2, 2, 2, 2), mode="replicate")
    padded_in_hand = F.pad(obs["eye_in_hand"].float(), (2, 2, 2, 2), mode="replicate")
    for i in range(16):
        windows = [
            (dy, dx)
            for dy in range(5)
            for dx in range(5)
            if torch.equal(padded[i, :, dy : dy + 8, dx : dx + 8], out["eye_to_hand"][i].float())
        ]
        assert windows, f"sample {i} is not a shifted window of its padded image"
        dy, dx = windows[0]
        assert torch.equal(padded_in_hand[i, :, dy : dy + 8, dx : dx + 8], out["eye_in_hand"][i].float())
    assert torch.equal(out["saliency"][:, 0], out["eye_to_hand"][:, 0])


def test_random_conv_matches_a_per_sample_reference():
    obs = three_views(batch=4, size=9)
    out = random_conv(obs, torch.Generator().manual_seed(7))
    kernels = torch.randn(4 * 3, 3, 3, 3, generator=torch.Generator().manual_seed(7))
    for view in ("eye_in_hand", "eye_to_hand"):
        x = obs[view].float() / 255
        assert out[view].shape == x.shape and out[view].dtype == torch.float32
        assert out[view].min() >= 0 and out[view].max() <= 1
        for i in range(4):
            ref = torch.sigmoid(
                F.conv2d(F.pad(x[i : i + 1], (1, 1, 1, 1), mode="replicate"), kernels[3 * i : 3 * i + 3])
            )
            torch.testing.assert_close(out[view][i : i + 1], ref)
    # the saliency map is not a camera image: it passes through, as float in [0, 1]
    torch.testing.assert_close(out["saliency"], obs["saliency"].float() / 255)


def test_random_conv_draws_a_new_kernel_per_sample():
    same = torch.rand(1, 3, 8, 8).repeat(2, 1, 1, 1)
    out = random_conv({"eye_to_hand": same})["eye_to_hand"]
    assert not torch.allclose(out[0], out[1])
