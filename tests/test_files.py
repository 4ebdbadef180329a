"""Files written whole: the old file survives a failed write, and no temporary file is left."""

from __future__ import annotations

import pytest

from dcct.files import _UMASK, StorageError, open_append, replacing, write_text_whole


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    path = tmp_path / "sweep.json"
    write_text_whole(path, "old\n")
    with pytest.raises(RuntimeError, match="mid-write"), replacing(path) as tmp:
        tmp.write_text("half")
        raise RuntimeError("mid-write")
    assert path.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sweep.json"]


def test_a_finished_write_replaces_the_file_from_a_private_temporary_with_the_suffix(tmp_path):
    path = tmp_path / "eval.mp4"
    path.write_bytes(b"old")
    with replacing(path, ".tmp.mp4") as tmp:
        assert tmp.parent == tmp_path and tmp.name.endswith(".tmp.mp4") and tmp.stat().st_size == 0
        tmp.write_bytes(b"new")
    assert path.read_bytes() == b"new" and not tmp.exists()
    assert path.stat().st_mode & 0o777 == 0o666 & ~_UMASK


def test_two_writers_never_share_a_temporary(tmp_path):
    path = tmp_path / "summary.json"
    with replacing(path) as first, replacing(path) as second:
        assert first != second


@pytest.mark.parametrize("planted", ["summary.json", "summary.json.tmp", ".summary.json.tmp"])
def test_a_planted_symlink_is_never_followed(tmp_path, planted):
    victim = tmp_path / "victim"
    victim.write_text("precious\n")
    (tmp_path / planted).symlink_to(victim)
    write_text_whole(tmp_path / "summary.json", "new\n")
    assert victim.read_text() == "precious\n"
    assert not (tmp_path / "summary.json").is_symlink() and (tmp_path / "summary.json").read_text() == "new\n"


def test_appending_refuses_a_symlink(tmp_path):
    victim = tmp_path / "victim"
    victim.write_text("precious\n")
    (tmp_path / "train.csv").symlink_to(victim)
    with pytest.raises(StorageError, match="train.csv .*symlink"):
        open_append(tmp_path / "train.csv")
    assert victim.read_text() == "precious\n"


@pytest.mark.parametrize(
    "make, reason",
    [
        (lambda d: (d / "f").mkdir(), "a folder is in the way"),
        (lambda d: (d / "parent").write_text(""), "not a folder"),
    ],
)
def test_an_os_error_is_one_line_naming_the_file_and_the_fix(tmp_path, make, reason):
    make(tmp_path)
    target = tmp_path / "f" if reason.startswith("a folder") else tmp_path / "parent" / "f"
    with pytest.raises(StorageError, match=reason) as info:
        write_text_whole(target, "x")
    assert str(target) in str(info.value) and "\n" not in str(info.value)
