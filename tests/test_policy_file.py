"""`dcct export`, `dcct.load_policy` and `dcct eval FILE`: the exported policy acts as the checkpoint does."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

import dcct
from dcct.cli import main
from dcct.envs import make_env
from dcct.train.evaluate import evaluate
from dcct.train.policy import load_checkpoint_policy
from dcct.views import ALL_VIEWS

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def demo_file(tmp_path_factory) -> Path:
    return record_demo_file(tmp_path_factory.mktemp("demos"))


sys.path.insert(0, str(Path(__file__).parent / "train"))
from tiny_runs import record_demo_file, tiny  # noqa: E402


@pytest.fixture(scope="module")
def run(demo_file, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("export") / "run"
    assert main(tiny(demo_file, "--method", "dcct", "--steps", "100", "--out", str(out))) == 0
    return out


def _episodes(policy, config, n: int = 2):
    env = make_env(config.task, views=ALL_VIEWS, image_size=config.image_size, saliency=config.saliency)
    try:
        return evaluate(policy, env, n, record_first=True)
    finally:
        env.close()


def test_export_then_eval_reproduces_the_checkpoint_on_the_same_seeds(run, capsys):
    out = run / "policy.safetensors"
    assert main(["export", str(run)]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    saved = load_checkpoint_policy(run, device="cpu")
    agent, config = saved.agent, saved.config
    policy = dcct.load_policy(out)
    assert policy.views == ("eye_in_hand", "eye_to_hand", "saliency") and policy.crop_size == config.crop_size
    reference, exported = _episodes(agent, config), _episodes(policy, config)
    assert (exported.success_last, exported.mean_return) == (reference.success_last, reference.mean_return)
    for a, b in zip(reference.frames, exported.frames, strict=True):  # the very same trajectory
        assert all(np.array_equal(a[v], b[v]) for v in a)

    assert main(["eval", str(out), "--episodes", "2"]) == 0
    from_file = capsys.readouterr().out
    assert main(["eval", str(run), "--episodes", "2"]) == 0
    from_checkpoint = capsys.readouterr().out
    assert from_file.split(": ", 1)[1] == from_checkpoint.split(": ", 1)[1]


def test_a_loaded_policy_is_a_plain_callable_on_one_observation_or_a_batch(run):
    main(["export", str(run), "--out", str(run / "p.safetensors")])
    policy = dcct.load_policy(run / "p.safetensors")
    env = make_env("reach", views=policy.views, image_size=policy.image_size)
    obs, _ = env.reset(seed=7)
    env.close()
    action = policy(obs)
    assert action.shape == (4,) and action.dtype == np.float32
    assert np.all(action >= policy.action_low) and np.all(action <= policy.action_high)
    batch = policy({v: np.stack([x, x]) for v, x in obs.items()})
    np.testing.assert_allclose(batch[0], action, rtol=0, atol=1e-6)  # a batch rounds differently
    meta = policy.meta
    assert meta["dcct"] == dcct.__version__ and meta["image_size"] == 48 and meta["crop_size"] == 44
    assert json.loads(json.dumps(meta)) == meta


def test_onnx_matches_pytorch_to_1e_5(run):
    pytest.importorskip("onnxruntime")
    pytest.importorskip("onnxscript")
    assert main(["export", str(run), "--out", str(run / "policy.onnx")]) == 0
    torch_policy = dcct.load_policy(run / "policy.safetensors") if (run / "policy.safetensors").exists() else None
    if torch_policy is None:
        main(["export", str(run)])
        torch_policy = dcct.load_policy(run / "policy.safetensors")
    onnx_policy = dcct.load_policy(run / "policy.onnx")
    env = make_env("reach", views=torch_policy.views, image_size=torch_policy.image_size)
    observations = [env.reset(seed=s)[0] for s in range(3)]
    env.close()
    batch = {v: np.stack([o[v] for o in observations]) for v in torch_policy.views}
    rng = np.random.default_rng(0)
    noise = {v: rng.integers(0, 256, x.shape, dtype=np.uint8) for v, x in batch.items()}
    for obs in (batch, noise, observations[0]):
        np.testing.assert_allclose(onnx_policy(obs), torch_policy(obs), rtol=0, atol=1e-5)
    assert onnx_policy.meta == torch_policy.meta


def test_an_actor_with_its_own_head_is_exported_with_that_head(demo_file, tmp_path):
    """FERM's actor reads its own head over the critic's trunk; the file must act through that head,
    not the critic's (whose weights differ from the first update on)."""
    run = tmp_path / "ferm"
    assert main(tiny(demo_file, "--method", "ferm", "--steps", "100", "--out", str(run))) == 0
    assert main(["export", str(run)]) == 0
    saved = load_checkpoint_policy(run, device="cpu")
    agent, config = saved.agent, saved.config
    assert agent.actor_head is not None
    policy = dcct.load_policy(run / "policy.safetensors")
    env = make_env(config.task, views=policy.views, image_size=policy.image_size)
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        np.testing.assert_allclose(policy(obs), agent.act(obs, eval_mode=True), rtol=0, atol=1e-6)
    env.close()
