"""A fuzz of every subcommand's flags and files: whatever the input, `dcct` ends with a status and at
most one `error:` line, never a Python traceback."""

from __future__ import annotations

import json
import traceback
from pathlib import Path

import pytest
import torch

from dcct.cli import main

BAD_NUMBERS = ["-1", "4294967296", "nan", "inf", "-inf", "1e400", "99999999999"]
SEEDED = ["demos --task reach --out {tmp}/d.npz", "render --task reach --out {tmp}/v.png", "experts --task reach"]
TRAIN = "train --preset cpu --out {tmp}/run"


def _files(tmp: Path) -> dict[str, Path]:
    (tmp / "a_file").write_text("x")
    (tmp / "folder").mkdir()
    configs = {
        "cfg_section": {"sac": 5},
        "cfg_type": {"image_size": "big"},
        "cfg_lr": {"sac": {"actor_lr": -1}},
        "cfg_list": {"method": ["dcct"]},
        "cfg_deep": json.loads("[" * 50 + "]" * 50),
        "cfg_long": {"task": "x" * 100_000},
    }
    out = {"a_file": tmp / "a_file", "folder": tmp / "folder"}
    for name, value in configs.items():
        (tmp / f"{name}.json").write_text(json.dumps(value))
        out[name] = tmp / f"{name}.json"
    (tmp / "cfg_recursion.json").write_text("[" * 100_000 + "]" * 100_000)
    out["cfg_recursion"] = tmp / "cfg_recursion.json"
    digits = "7" * 5000  # over Python's limit on an int's digits (4300)
    (tmp / "cfg_bigint.json").write_text(f'{{"seed": {digits}}}')
    out["cfg_bigint"] = tmp / "cfg_bigint.json"
    bigint_run = tmp / "bigint_run"
    bigint_run.mkdir()
    (bigint_run / "config.json").write_text(f'{{"task": "reach", "seed": {digits}}}')
    out["bigint_run"] = bigint_run
    sweep = tmp / "sweep"
    (sweep / "runs" / "r").mkdir(parents=True)
    (sweep / "runs" / "r" / "eval.csv").write_bytes(b"step,success_last\n0,\xff\xfe\n")
    (sweep / "sweep.json").write_text("{}")
    out["sweep"] = sweep
    run = tmp / "badutf_run"
    run.mkdir()
    (run / "train.csv").write_bytes(b"step\n\xff\n")
    out["badutf_run"] = run
    for name, state in {
        "no_agent": {"config": "{}", "counters": {"step": 0}},
        "wrong_config": {"config": 5, "agent": {}, "counters": {"step": 0}},
        "config_list": {"config": "[1]", "agent": {}, "counters": {"step": 0}},
    }.items():
        from dcct.train.checkpoint import save_checkpoint

        out[name] = save_checkpoint(tmp / f"{name}.pt", state)
    return out


def _cases() -> list[str]:
    cases = []
    for base in SEEDED:
        cases += [f"{base} --seed {n}" for n in BAD_NUMBERS]
    cases += [f"eval {{tmp}}/nowhere --seed {n}" for n in BAD_NUMBERS]
    cases += ["eval {no_agent} --seed 4294967295 --episodes 2", "eval {no_agent} --seed 4294967290 --episodes 20"]
    cases += [f"{TRAIN} --seed {n}" for n in BAD_NUMBERS]
    for field in ("sac.actor-lr", "sac.critic-lr", "sac.alpha-lr", "curl.lr"):
        # 0 is a valid alpha-lr: it keeps the temperature fixed (tests/agents/test_sac.py)
        cases += [f"{TRAIN} --{field} {n}" for n in ("nan", "inf", "-1", *(() if "alpha" in field else ("0",)))]
    for field in ("sac.hidden-dim", "encoder.transformer.embed-dim", "encoder.feature-dim", "sac.batch-size"):
        cases += [f"{TRAIN} --{field} {n}" for n in ("10000000", "0", "-5")]
    cases += [f"{TRAIN} --saliency bogus", f"{TRAIN} --image-size 100000"]
    for name in (
        "cfg_section",
        "cfg_type",
        "cfg_lr",
        "cfg_list",
        "cfg_deep",
        "cfg_long",
        "cfg_recursion",
        "cfg_bigint",
    ):
        cases.append(f"train --preset cpu --config {{{name}}} --out {{tmp}}/run")
    for verb in ("demos --task reach --out", "render --task reach --out", "bench --quick --out", "floor --quick --out"):
        cases += [f"{verb} {{a_file}}/x.json", f"{verb} {{folder}}"]
    cases += ["render --task reach --out {tmp}/v.bogus", "export {no_agent} --out {a_file}/p.safetensors"]
    cases += ["report {sweep}", "train --resume {badutf_run}", "train --resume {bigint_run}"]
    for name in ("no_agent", "wrong_config", "config_list"):
        cases += [f"eval {{{name}}} --episodes 1", f"export {{{name}}} --out {{tmp}}/p.safetensors"]
    return cases


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    return _files(tmp_path_factory.mktemp("fuzz"))


def test_no_input_gives_a_traceback(files, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    tracebacks, statuses = [], {}
    for template in _cases():
        argv = template.format(tmp=tmp_path, **files).split()
        try:
            status = main(argv)
        except SystemExit as exc:
            status = exc.code
        except BaseException:  # what the fuzz counts
            tracebacks.append(f"{template}: {traceback.format_exc().splitlines()[-1]}")
            continue
        err = capsys.readouterr().err.strip().splitlines()
        errors = [line for line in err if line.startswith("error:")]
        statuses[template] = status
        if status == 0 or len(errors) != 1:
            tracebacks.append(f"{template}: status {status}, stderr {err[-3:]}")
    assert not tracebacks, f"{len(tracebacks)} tracebacks:\n" + "\n".join(tracebacks)
    assert len(statuses) == len(_cases())
    assert torch.get_num_threads() >= 1
