import numpy as np
import pytest

from dcct.envs import make_env
from dcct.envs.saliency import has_opencv_saliency, make_saliency, spectral_residual_numpy, to_uint8_map

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def frames():
    env = make_env("push", views=("eye_to_hand",), image_size=100)
    out = []
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        out.append(obs["eye_to_hand"].transpose(1, 2, 0).copy())
    env.close()
    return out


@pytest.mark.skipif(not has_opencv_saliency(), reason="needs opencv-contrib")
def test_numpy_port_matches_opencv(frames):
    opencv = make_saliency("spectral_residual")
    for frame in frames:
        ours, theirs = spectral_residual_numpy(frame), opencv(frame)
        assert ours.shape == theirs.shape == frame.shape[:2]
        assert np.abs(ours - theirs).max() < 0.01


def test_maps_are_in_unit_range_and_not_flat(frames):
    for method in ("spectral_residual", "fine_grained") if has_opencv_saliency() else ("spectral_residual",):
        sal = make_saliency(method)(frames[0])
        assert sal.dtype == np.float32 and sal.min() >= 0 and sal.max() <= 1
        assert sal.std() > 0.02


def test_none_method_is_zero_and_uint8_conversion(frames):
    assert not make_saliency("none")(frames[0]).any()
    stored = to_uint8_map(np.array([[0.0, 0.5], [1.0, 0.25]], np.float32))
    assert stored.shape == (1, 2, 2) and stored.dtype == np.uint8
    assert stored.tolist() == [[[0, 128], [255, 64]]]


def test_saliency_view_is_of_the_eye_to_hand_frame():
    env = make_env("reach", views=("eye_to_hand", "saliency"), image_size=64, seed=0)
    obs, _ = env.reset()
    expected = to_uint8_map(make_saliency("spectral_residual")(obs["eye_to_hand"].transpose(1, 2, 0)))
    np.testing.assert_array_equal(obs["saliency"], expected)
    env.close()


def test_without_opencv_contrib_the_numpy_port_is_used(monkeypatch, frames):
    import cv2

    from dcct.envs import saliency
    from dcct.errors import DcctError

    monkeypatch.delattr(cv2, "saliency", raising=False)
    assert saliency.make_saliency("spectral_residual") is spectral_residual_numpy
    with pytest.raises(DcctError, match="'fine_grained' needs OpenCV contrib"):
        saliency.make_saliency("fine_grained")


@pytest.mark.parametrize("level", [0, 97, 255])
def test_the_numpy_fallback_gives_zeros_on_a_flat_frame(level):
    import warnings

    from dcct.envs.saliency import spectral_residual_numpy

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no log(0) or invalid-value warnings either
        sal = spectral_residual_numpy(np.full((64, 64, 3), level, np.uint8))
        stripes = np.zeros((64, 64, 3), np.uint8)
        stripes[::2] = 255  # exactly-zero frequencies, without being flat
        striped = spectral_residual_numpy(stripes)
    assert sal.shape == (64, 64) and not sal.any()
    assert np.isfinite(striped).all() and striped.max() == pytest.approx(1.0)


def test_a_map_with_nan_is_an_error_not_a_silent_zero():
    from dcct.envs.saliency import to_uint8_map
    from dcct.errors import DcctError

    with pytest.raises(DcctError, match="NaN"):
        to_uint8_map(np.array([[0.5, np.nan]], np.float32))
