import random

import numpy as np
import pytest
import torch

from dcct.errors import DcctError
from dcct.train import checkpoint
from dcct.train.checkpoint import capture_rng_state, load_checkpoint, restore_rng_state, save_checkpoint


def _state(seed: int = 0) -> dict:
    g = torch.Generator().manual_seed(seed)
    return {
        "step": 1000 + seed,
        "agent": {"actor": {"w": torch.randn(4, 3, generator=g), "b": torch.zeros(3)}, "alpha": torch.tensor(0.1)},
        "replay": {"obs": np.arange(24, dtype=np.uint8).reshape(2, 3, 2, 2) + seed, "size": 2},
        "config": {"task": "reach", "views": ("eye_in_hand", "eye_to_hand")},
    }


def _assert_same(a, b):
    assert type(a) is type(b)
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            _assert_same(a[k], b[k])
    elif isinstance(a, torch.Tensor):
        assert a.dtype == b.dtype
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype
        np.testing.assert_array_equal(a, b)
    else:
        assert a == b


def test_round_trip_keeps_tensors_arrays_and_nesting(tmp_path):
    state = _state()
    path = save_checkpoint(tmp_path / "run" / "ckpt.pt", state)
    assert path == tmp_path / "run" / "ckpt.pt"
    loaded = load_checkpoint(path)
    _assert_same(loaded, state)  # the marker is stripped: same keys as what was saved
    assert "_meta" not in loaded
    assert not (tmp_path / "run" / "ckpt.pt.tmp").exists()


def test_the_marker_key_is_reserved(tmp_path):
    with pytest.raises(DcctError, match="reserved"):
        save_checkpoint(tmp_path / "c.pt", {"_meta": 1})


def test_crash_mid_write_leaves_the_old_checkpoint_whole(tmp_path, monkeypatch):
    path = tmp_path / "ckpt.pt"
    old = _state(0)
    save_checkpoint(path, old)
    old_bytes = path.read_bytes()

    def dying_save(obj, f, *args, **kwargs):
        f.write(b"PK\x03\x04 half a checkpoint")
        raise KeyboardInterrupt("killed mid-write")

    monkeypatch.setattr(checkpoint.torch, "save", dying_save)
    with pytest.raises(KeyboardInterrupt):
        save_checkpoint(path, _state(1))
    monkeypatch.undo()

    assert path.read_bytes() == old_bytes
    _assert_same(load_checkpoint(path), old)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ckpt.pt"], "no half file is left behind"


def test_a_new_save_replaces_the_old_one(tmp_path):
    path = tmp_path / "ckpt.pt"
    save_checkpoint(path, _state(0))
    save_checkpoint(path, _state(1))
    assert load_checkpoint(path)["step"] == 1001


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(DcctError, match="not found"):
        load_checkpoint(tmp_path / "nope.pt")


def test_truncated_file_names_the_path(tmp_path):
    path = save_checkpoint(tmp_path / "ckpt.pt", _state())
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(DcctError, match="truncated or corrupted") as info:
        load_checkpoint(path)
    message = str(info.value)
    assert str(path) in message and "delete it" in message
    assert "\n" not in message


@pytest.mark.parametrize("garbage", [b"", b"not a checkpoint at all" * 50, bytes(range(256)) * 4])
def test_garbage_file_is_a_clear_error(tmp_path, garbage):
    path = tmp_path / "ckpt.pt"
    path.write_bytes(garbage)
    with pytest.raises(DcctError, match=f"checkpoint {path}: unreadable"):
        load_checkpoint(path)


@pytest.mark.parametrize("content", [{"step": 3}, torch.zeros(3), {"_meta": {"format": "other"}}])
def test_file_without_the_marker_is_refused(tmp_path, content):
    path = tmp_path / "foreign.pt"
    torch.save(content, path)
    with pytest.raises(DcctError, match="not a dcct checkpoint"):
        load_checkpoint(path)


def test_unknown_format_version_is_refused(tmp_path):
    path = tmp_path / "future.pt"
    torch.save({"_meta": {"format": "dcct-checkpoint", "version": 99}}, path)
    with pytest.raises(DcctError, match="version 99 is not supported"):
        load_checkpoint(path)


def _draw() -> tuple:
    return (
        [random.random() for _ in range(3)],
        np.random.rand(3).tolist(),
        np.random.randint(0, 1 << 30, size=3).tolist(),
        torch.rand(3).tolist(),
        torch.randn(3, device="cuda").tolist() if torch.cuda.is_available() else None,
    )


def test_rng_round_trip_through_a_checkpoint(tmp_path):
    random.seed(1)
    np.random.seed(2)
    torch.manual_seed(3)
    _draw()  # move away from the seeded state
    path = save_checkpoint(tmp_path / "ckpt.pt", {"rng": capture_rng_state()})
    first = _draw()
    second = _draw()
    assert first != second, "the RNGs advance"
    restore_rng_state(load_checkpoint(path)["rng"])
    assert _draw() == first


def test_rng_state_must_be_complete():
    state = capture_rng_state()
    del state["numpy"]
    with pytest.raises(DcctError, match="'numpy'"):
        restore_rng_state(state)
