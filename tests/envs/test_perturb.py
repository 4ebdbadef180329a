"""Visual robustness perturbations: they change the pictures, never the physics, and undo cleanly."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dcct.cli import main
from dcct.envs import make_env
from dcct.envs.perturb import PERTURBATIONS, parse_perturbations
from dcct.envs.perturber import Perturber
from dcct.errors import DcctError

pytestmark = pytest.mark.slow

SIZE = 48
VIEWS = ("eye_in_hand", "eye_to_hand")
ACTIONS = [
    np.array([0.5, -0.3, 0.2, 1.0], np.float32),
    np.array([-0.2, 0.4, -0.6, -1.0], np.float32),
    np.array([0.1, 0.1, -0.1, 0.0], np.float32),
]
MODEL_ARRAYS = (
    "geom_rgba",
    "mat_rgba",
    "mat_texid",
    "tex_data",
    "light_dir",
    "light_diffuse",
    "light_ambient",
    "light_specular",
    "light_active",
    "cam_pos",
    "cam_quat",
    "cam_fovy",
    "geom_pos",
    "geom_size",
    "body_mass",
    "geom_contype",
)


@pytest.fixture(scope="module")
def clean_env():
    env = make_env("push", views=VIEWS, image_size=SIZE)
    yield env
    env.close()


@pytest.fixture(scope="module")
def perturbed_env():
    env = make_env("push", views=VIEWS, image_size=SIZE, perturbation="color-easy")
    yield env
    env.close()


def physics(env) -> dict[str, np.ndarray]:
    data = env.mujoco_data
    return {
        "qpos": data.qpos.copy(),
        "qvel": data.qvel.copy(),
        "goal": np.array(env.fetch.goal, copy=True),
        "mocap_pos": data.mocap_pos.copy(),
    }


def assert_same_physics(a: dict, b: dict) -> None:
    for key, value in a.items():
        np.testing.assert_array_equal(value, b[key], err_msg=key)


def model_snapshot(env) -> dict[str, np.ndarray]:
    model = env.mujoco_model
    out = {name: getattr(model, name).copy() for name in MODEL_ARRAYS}
    head = model.vis.headlight
    out["headlight"] = np.concatenate([head.ambient, head.diffuse, head.specular, [head.active]])
    return out


@pytest.mark.parametrize("name", list(PERTURBATIONS))
def test_perturbation_changes_the_picture_and_not_the_physics(name, clean_env, perturbed_env):
    seed = 3
    clean_obs, clean_info = clean_env.reset(seed=seed)
    perturbed_env.set_perturbation(name)
    assert perturbed_env.perturbation == (name,)
    obs, info = perturbed_env.reset(seed=seed)
    assert obs["eye_to_hand"].shape == clean_obs["eye_to_hand"].shape
    assert not np.array_equal(obs["eye_to_hand"], clean_obs["eye_to_hand"]), f"{name} left the eye-to-hand frame as is"
    assert_same_physics(physics(clean_env), physics(perturbed_env))
    np.testing.assert_array_equal(info["robot_state"], clean_info["robot_state"])
    for action in ACTIONS:
        _, clean_reward, _, _, clean_info = clean_env.step(action)
        _, reward, _, _, info = perturbed_env.step(action)
        assert reward == clean_reward and info["is_success"] == clean_info["is_success"]
    assert_same_physics(physics(clean_env), physics(perturbed_env))
    np.testing.assert_array_equal(info["robot_state"], clean_info["robot_state"])


@pytest.mark.parametrize("name", list(PERTURBATIONS))
def test_the_draw_depends_only_on_the_seed(name, perturbed_env):
    perturbed_env.set_perturbation(name)
    first, _ = perturbed_env.reset(seed=5)
    perturbed_env.reset(seed=6)
    again, _ = perturbed_env.reset(seed=5)
    for view in VIEWS:
        np.testing.assert_array_equal(first[view], again[view])
    # Another perturbation seed over the same physics state gives another scene.
    perturber: Perturber = perturbed_env._perturber
    perturber.apply(7)
    seven = perturbed_env._observe()["eye_to_hand"]
    perturber.apply(8)
    eight = perturbed_env._observe()["eye_to_hand"]
    perturber.apply(7)
    np.testing.assert_array_equal(perturbed_env._observe()["eye_to_hand"], seven)
    assert not np.array_equal(seven, eight), f"{name}: seeds 7 and 8 drew the same scene"


def test_a_fresh_env_draws_the_same_scene_for_the_same_seeds():
    frames = []
    for _ in range(2):
        env = make_env("push", views=("eye_to_hand",), image_size=SIZE, seed=11, perturbation="color-hard,camera-hard")
        env.reset()  # seeded by the constructor's seed
        obs, _ = env.reset()  # unseeded: its perturbation seed comes from the env's seeded RNG
        frames.append(obs["eye_to_hand"])
        env.close()
    np.testing.assert_array_equal(frames[0], frames[1])


def test_clean_scene_is_bit_identical_after_perturbed_episodes():
    env = make_env("push", views=VIEWS, image_size=SIZE)
    before_model = model_snapshot(env)
    before, _ = env.reset(seed=2)
    env.set_perturbation("all")  # every perturbation at once, texture included
    assert env.perturbation == tuple(PERTURBATIONS)
    for seed in (2, 9):
        env.reset(seed=seed)
        for action in ACTIONS:
            env.step(action)
    assert not np.array_equal(env.reset(seed=2)[0]["eye_to_hand"], before["eye_to_hand"])
    env.set_perturbation(None)
    after_model = model_snapshot(env)
    for key in before_model:
        np.testing.assert_array_equal(before_model[key], after_model[key], err_msg=key)
    after, _ = env.reset(seed=2)
    for view in VIEWS:
        np.testing.assert_array_equal(before[view], after[view])
    env.close()


def test_state_snapshot_keeps_the_perturbed_scene(perturbed_env):
    perturbed_env.set_perturbation("texture,distractors")
    perturbed_env.reset(seed=4)
    perturbed_env.step(ACTIONS[0])
    state = perturbed_env.get_state()
    continued = perturbed_env.step(ACTIONS[1])[0]
    perturbed_env.reset(seed=12)  # another draw
    perturbed_env.set_state(state)  # draws seed 4's scene again
    resumed = perturbed_env.step(ACTIONS[1])[0]
    for view in VIEWS:
        np.testing.assert_array_equal(continued[view], resumed[view])


def test_parse_perturbations():
    assert parse_perturbations("color-hard, camera-easy") == ["color-hard", "camera-easy"]
    assert parse_perturbations("all") == list(PERTURBATIONS)
    assert parse_perturbations(["texture", "texture", "lighting"]) == ["texture", "lighting"]
    with pytest.raises(DcctError, match=r"unknown perturbation 'colr'; choose from color-easy, color-hard, "):
        parse_perturbations("color-hard,colr")
    with pytest.raises(DcctError, match="no perturbation named"):
        parse_perturbations(" , ")
    with pytest.raises(DcctError, match="unknown perturbation 'colr'"):
        make_env("reach", views=("eye_to_hand",), image_size=32, perturbation="colr")


def test_cli_unknown_perturbation_is_one_line_exit_2(tmp_path, capsys):
    out = tmp_path / "pic.png"
    assert main(["render", "--task", "reach", "--out", str(out), "--perturb", "colr"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: unknown perturbation 'colr'; choose from ") and err.count("\n") == 1
    assert not out.exists()
    # eval checks the names before it looks for a checkpoint
    assert main(["eval", str(tmp_path), "--perturb", "colr"]) == 2
    assert capsys.readouterr().err.startswith("error: unknown perturbation 'colr'")


def test_render_perturb_all_writes_a_png(tmp_path, capsys):
    from PIL import Image

    out = tmp_path / "perturbations.png"
    assert main(["render", "--task", "reach", "--out", str(out), "--perturb", "all", "--image-size", "48"]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    with Image.open(out) as image:
        width, height = image.size
    assert image.format == "PNG" and height > width  # one row per perturbation, clean first


def test_eval_perturb_end_to_end(tmp_path, capsys):
    run = tmp_path / "run"
    assert (
        main(
            [
                "train",
                "--task",
                "reach",
                "--method",
                "ferm",
                "--preset",
                "cpu",
                "--image-size",
                "48",
                "--crop-size",
                "44",
                "--init-random-steps",
                "20",
                "--steps",
                "40",
                "--eval-every",
                "40",
                "--eval-episodes",
                "1",
                "--log-every",
                "20",
                "--checkpoint-every",
                "40",
                "--video-every",
                "0",
                "--pretrain-iters",
                "2",
                "--curl.batch-size",
                "8",
                "--sac.batch-size",
                "8",
                "--sac.hidden-dim",
                "32",
                "--encoder.cnn-filters",
                "8",
                "--demo-episodes",
                "1",
                "--replay-capacity",
                "500",
                "--quiet",
                "--out",
                str(run),
            ]
        )
        == 0
    )
    capsys.readouterr()
    assert (
        main(
            [
                "eval",
                str(run),
                "--episodes",
                "1",
                "--seed",
                "123",
                "--perturb",
                "color-hard,distractors",
                "--device",
                "cpu",
            ]
        )
        == 0
    )
    printed = capsys.readouterr().out
    for label in ("clean", "color-hard", "distractors", "robustness.json"):
        assert label in printed
    report = json.loads((run / "robustness.json").read_text())
    assert report["episodes"] == 1 and report["seed_base"] == 123
    assert report["method"] == "ferm" and report["task"] == "reach" and report["step"] == 40
    assert list(report["perturbations"]) == ["color-hard", "distractors"]
    # Names, not paths: a committed copy of the report must not carry the machine's directories.
    assert report["run"] == run.name and report["checkpoint"] == "checkpoint.pt"
    for rates in (report["clean"], *report["perturbations"].values()):
        assert 0.0 <= rates["success_last"] <= rates["success_any"] <= 1.0
        assert -50.0 <= rates["mean_return"] <= 0.0
    for rates in report["perturbations"].values():
        assert rates["kept"] is None if report["clean"]["success_last"] == 0 else rates["kept"] >= 0
