"""Every subcommand, given bad values, says so in one line (`error: ...`) and exits with status 2."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from dcct.cli import main


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("bad")
    out = {"dir": d / "a_dir", "empty_dir_run": d / "empty_run"}
    out["dir"].mkdir()
    out["empty_dir_run"].mkdir()
    for suffix in (".pt", ".npz", ".json", ".safetensors", ".onnx"):
        (d / f"empty{suffix}").write_bytes(b"")
        out[f"empty{suffix}"] = d / f"empty{suffix}"
    whole = {
        ".pt": lambda p: torch.save({"_meta": {"format": "dcct-checkpoint", "version": 2}, "x": torch.zeros(999)}, p),
        ".npz": lambda p: np.savez(p, a=np.zeros(999)),
        ".json": lambda p: p.write_text(json.dumps({"rows": [{"method": "ferm", "update_ms": 1.0}] * 50})),
        ".safetensors": lambda p: __import__("safetensors.torch").torch.save_file({"w": torch.zeros(999)}, str(p)),
    }
    for suffix, write in whole.items():
        path = d / f"truncated{suffix}"
        write(path)
        data = path.read_bytes()
        path.write_bytes(data[: len(data) // 2])
        out[f"truncated{suffix}"] = path
    (d / "list.json").write_text("[1, 2]")
    out["list.json"] = d / "list.json"
    return out


def run(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exc:  # argparse
        return int(exc.code or 0)


CASES = [
    # demos
    ("demos --task reach --episodes many --out {tmp}/d.npz", "invalid int value"),
    ("demos --task reach --episodes 0 --out {tmp}/d.npz", "episodes"),
    ("demos --task reach --image-size 8 --out {tmp}/d.npz", "image size"),
    ("demos --task reach --out {dir}", "directory"),
    ("demos --task stack --out {tmp}/d.npz", "invalid choice"),
    ("demos --task reach", "required"),
    # render
    ("render --task reach --out {tmp}/v.png --image-size 5000", "image size"),
    ("render --task reach --out {dir}", "directory"),
    ("render --task reach --out {tmp}/v.png --perturb fog", "fog"),
    # experts
    ("experts --task reach --episodes 0", "episodes"),
    ("experts --episodes x", "invalid int value"),
    # train
    ("train --steps x", "invalid int value"),
    ("train --preset cpu --steps -1", "--steps must be a non-negative integer"),
    ("train --preset cpu --stop-at 0", "a step is a whole number above 0"),
    ("train --preset cpu --stop-at soon", "invalid int value"),
    ("train --preset cpu --config {empty_json}", "config file"),
    ("train --preset cpu --config {truncated_json}", "config file"),
    ("train --preset cpu --config {list_json}", "config file"),
    ("train --preset cpu --config {dir}", "config file"),
    ("train --preset cpu --config {tmp}/missing.json", "not found"),
    ("train --preset cpu --demos {empty_npz} --out {tmp}/r1", "demo"),
    ("train --preset cpu --demos {truncated_npz} --out {tmp}/r2", "demo"),
    ("train --preset cpu --demos {dir} --out {tmp}/r3", "demo"),
    ("train --resume {tmp}/nowhere", "not a dcct run directory"),
    ("train --resume {empty_pt}", "not a dcct run directory"),
    ("train --preset cpu --out {empty_pt}", "is a file"),
    # sweep
    ("sweep table1 --seeds 0 --dry-run", "--seeds must be at least 1"),
    ("sweep nope --dry-run", "nope"),
    ("sweep table1 --tasks stack --dry-run", "unknown task"),
    # report
    ("report {tmp}/nowhere", "nowhere"),
    ("report {empty_json}", "empty.json"),
    ("report {empty_dir_run}", "empty_run"),
    # bench and floor
    ("bench --methods resnet", "resnet"),
    ("bench --repeats 0 --quick", "repeats"),
    ("floor --bench {empty_json}", "not a `dcct bench --out` JSON"),
    ("floor --bench {truncated_json}", "not a `dcct bench --out` JSON"),
    ("floor --bench {list_json}", "not a `dcct bench --out` JSON"),
    ("floor --bench {dir}", "not a `dcct bench --out` JSON"),
    ("floor --count-batch 0", "count"),
    # eval
    ("eval {empty_pt}", "unreadable"),
    ("eval {truncated_pt}", "unreadable"),
    ("eval {empty_dir_run}", "no checkpoint found"),
    ("eval {empty_safetensors}", "unreadable"),
    ("eval {truncated_safetensors}", "unreadable"),
    ("eval {empty_onnx}", "unreadable"),
    ("eval {empty_npz}", "unreadable"),
    ("eval {dir} --episodes 0", "--episodes must be at least 1"),
    ("eval {empty_pt} --episodes zero", "invalid int value"),
    # export
    ("export {tmp}/nowhere", "no checkpoint found"),
    ("export {truncated_pt} --out {tmp}/p.safetensors", "unreadable"),
    ("export {empty_pt} --out {dir}", "is a directory"),
    ("export {empty_pt} --out {tmp}/p.txt", "unknown policy format"),
    ("export {empty_pt} --out {tmp}/no/such/p.safetensors", "does not exist"),
]


#: Bad input that is refused only once the env or the training stack, and with it MuJoCo, is imported:
#: every train, eval and export case, and these. They run in the slow tier.
NEEDS_MUJOCO = {
    "demos --task reach --image-size 8 --out {tmp}/d.npz",
    "render --task reach --out {tmp}/v.png --image-size 5000",
    "render --task reach --out {tmp}/v.png --perturb fog",
}


def _case(template: str, message: str) -> pytest.param:
    slow = template.split()[0] in ("train", "eval", "export") or template in NEEDS_MUJOCO
    return pytest.param(template, message, id=template.split()[0] + ":" + template, marks=[pytest.mark.slow] * slow)


@pytest.mark.parametrize("template, message", [_case(*c) for c in CASES])
def test_bad_input_is_one_line_and_status_2(template, message, files, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = template.format(tmp=tmp_path, **{k.replace(".", "_"): str(v) for k, v in files.items()}).split()
    status = run(argv)
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert status == 2, captured.err
    assert len(lines) == 1 and lines[0].startswith("error: "), captured.err
    assert message in lines[0]
    assert not (tmp_path / "runs").exists(), "nothing is written for bad input"


def test_every_subcommand_is_covered():
    from dcct.cli import build_parser

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    assert set(sub.choices) == {c[0].split()[0] for c in CASES}
