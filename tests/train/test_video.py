import imageio.v2 as imageio
import numpy as np
import pytest

from dcct.errors import DcctError
from dcct.train.video import compose_frame, write_episode_video

SIZE = 24
GAP = 2  # views_side_by_side's default spacer


def _frames(n: int, size: int = SIZE) -> list[dict[str, np.ndarray]]:
    rng = np.random.default_rng(0)

    def image(channels: int) -> np.ndarray:
        # Coarse 4x4 blocks of random colour: still synthetic, but less like pure noise to the codec.
        coarse = rng.integers(0, 256, (channels, size // 4, size // 4), dtype=np.uint8)
        return np.repeat(np.repeat(coarse, 4, axis=1), 4, axis=2)

    return [{"saliency": image(1), "eye_to_hand": image(3), "eye_in_hand": image(3)} for _ in range(n)]


def test_video_has_every_frame_at_the_composed_size(tmp_path):
    scale = 2
    path = write_episode_video(tmp_path / "videos" / "eval_1000.mp4", _frames(12), fps=25, scale=scale)
    assert path == tmp_path / "videos" / "eval_1000.mp4"
    assert [p.name for p in path.parent.iterdir()] == ["eval_1000.mp4"]
    with imageio.get_reader(path) as reader:
        video = [np.asarray(f) for f in reader]
    assert len(video) == 12
    width = scale * (3 * SIZE + 2 * GAP)
    assert video[0].shape == (scale * SIZE, width, 3)

    # Canonical order puts saliency last (rightmost): a grey image, so R == G == B up to codec noise.
    margin = 4  # chroma is subsampled 2x2, so stay clear of the spacer edge
    saliency = np.stack(video)[:, margin:-margin, width - scale * SIZE + margin : -margin].astype(int)
    assert np.abs(saliency[..., 0] - saliency[..., 1]).mean() < 3
    assert np.abs(saliency[..., 1] - saliency[..., 2]).mean() < 3
    # ...while the colour panels are not grey at all.
    colour = np.stack(video)[:, margin:-margin, margin : scale * SIZE - margin].astype(int)
    assert np.abs(colour[..., 0] - colour[..., 1]).mean() > 20


def test_odd_sizes_are_padded_to_even():
    picture = compose_frame({"eye_to_hand": np.zeros((3, 7, 7), np.uint8)}, scale=3)
    assert picture.shape == (22, 22, 3)
    assert (picture[21] == 255).all() and (picture[:21, :21] == 0).all()


def test_bad_arguments_are_clear_errors(tmp_path):
    with pytest.raises(DcctError, match="no frames"):
        write_episode_video(tmp_path / "a.mp4", [])
    with pytest.raises(DcctError, match=r"must end in \.mp4"):
        write_episode_video(tmp_path / "a.gif", _frames(1))
    with pytest.raises(DcctError, match="scale"):
        write_episode_video(tmp_path / "a.mp4", _frames(1), scale=0)
    with pytest.raises(DcctError, match="frames differ"):
        write_episode_video(tmp_path / "a.mp4", _frames(1) + _frames(1, size=16))
    assert list(tmp_path.iterdir()) == []
