"""Files written whole: the old file survives a failed write, and no temporary file is left."""

from __future__ import annotations

import pytest

from dcct.files import replacing, write_text_whole


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    path = tmp_path / "sweep.json"
    write_text_whole(path, "old\n")
    with pytest.raises(RuntimeError, match="mid-write"), replacing(path) as tmp:
        tmp.write_text("half")
        raise RuntimeError("mid-write")
    assert path.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sweep.json"]


def test_a_finished_write_replaces_the_file_under_the_temporary_name_given(tmp_path):
    path = tmp_path / "eval.mp4"
    path.write_bytes(b"old")
    with replacing(path, "eval.tmp.mp4") as tmp:
        assert tmp.name == "eval.tmp.mp4" and not tmp.exists()
        tmp.write_bytes(b"new")
    assert path.read_bytes() == b"new" and not tmp.exists()
