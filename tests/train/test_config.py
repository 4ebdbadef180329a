import json

import pytest

from dcct.errors import DcctError
from dcct.methods import METHODS
from dcct.registry import TABLE1_TASKS
from dcct.train.config import (
    TrainConfig,
    all_fields,
    config_from_dict,
    load_config_file,
    preset,
    resolve_config,
)
from dcct.train.config_fields import describe_fields, field_docs, parse_value
from dcct.train.levers import spelled_flag


def test_presets_follow_the_design():
    paper = preset("paper", "push", "dcct")
    assert (paper.image_size, paper.crop_size, paper.sac.batch_size, paper.curl.iterations) == (100, 84, 128, 2000)
    assert (paper.encoder.transformer.embed_dim, paper.encoder.first_conv_stride, paper.encoder.tokenizer_filters) == (
        128,
        1,
        None,
    )
    assert (paper.sac.critic_tau, paper.sac.encoder_tau, paper.sac.init_temperature) == (0.01, 0.05, 0.1)
    cpu = preset("cpu", "reach", "ferm")
    assert (cpu.image_size, cpu.crop_size, cpu.sac.batch_size) == (64, 56, 64)
    assert cpu.views == ("eye_in_hand", "eye_to_hand")
    assert preset("cpu", "reach", "dcct").views == ("eye_in_hand", "eye_to_hand", "saliency")


def test_nested_overrides_and_dict_round_trip():
    config = preset("cpu").with_overrides({"sac.batch_size": 32, "encoder.transformer.embed_dim": 32, "steps": 10})
    assert (config.sac.batch_size, config.encoder.transformer.embed_dim, config.steps) == (32, 32, 10)
    assert config.sac.discount == 0.99, "untouched fields keep the preset's value"
    assert config_from_dict(json.loads(json.dumps(config.to_dict()))) == config


def test_a_config_file_may_be_partial(tmp_path):
    path = tmp_path / "c.json"
    path.write_text(json.dumps({"preset": "cpu", "eval_every": 500, "sac": {"batch_size": 16}}))
    config = config_from_dict({**preset("cpu").to_dict(), **load_config_file(path)})
    assert (config.eval_every, config.sac.batch_size, config.image_size) == (500, 16, 64)


def test_every_field_is_documented_and_parseable():
    fields = all_fields()
    assert "sac.batch_size" in fields and "encoder.fusion" in fields and "demo_fraction" in fields
    listing = describe_fields()
    assert len(listing.splitlines()) == len(fields)
    docs = field_docs()
    undocumented = [name for name in fields if not docs.get(name)]
    assert not undocumented, f"fields without a docstring: {undocumented}"
    for name, line in zip(fields, listing.splitlines(), strict=True):
        assert line.startswith(spelled_flag(name) + " ") and line.endswith(docs[name]), line
    assert parse_value("none", fields["demo_fraction"], "demo_fraction") is None
    assert parse_value("0.25", fields["demo_fraction"], "demo_fraction") == 0.25
    assert parse_value("mean", fields["encoder.fusion"], "encoder.fusion") == "mean"
    with pytest.raises(DcctError, match="is not one of"):
        parse_value("sum", fields["encoder.fusion"], "encoder.fusion")


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"crop_size": 120}, "larger than --image-size"),
        ({"steps": -1}, "--steps must be a non-negative integer"),
        ({"eval_episodes": 0}, "--eval-episodes must be a positive integer"),
        ({"demo_fraction": 1.5}, "--demo-fraction must be in"),
        ({"task": "stack"}, "unknown task"),
        ({"method": "resnet"}, "unknown method"),
        ({"sac.discount": 2.0}, "discount must be in"),
        ({"bogus": 1}, "unknown config field 'bogus'"),
    ],
)
def test_out_of_range_values_are_refused(overrides, message):
    with pytest.raises(DcctError, match=message):
        TrainConfig().with_overrides(overrides)


def test_bad_config_files(tmp_path):
    with pytest.raises(DcctError, match="not found"):
        load_config_file(tmp_path / "missing.json")
    broken = tmp_path / "broken.json"
    broken.write_text("{not json")
    with pytest.raises(DcctError, match="is not valid JSON"):
        load_config_file(broken)


def test_paper_budgets_cover_table_1_and_the_cpu_recipe_is_the_same_for_every_method():
    table1_largest = {"reach": 19_000, "pick_and_place": 83_000, "push": 203_000}
    for task, largest in table1_largest.items():
        assert preset("paper", task).steps >= 1.2 * largest
    paper = preset("paper", "push")
    assert (paper.demo_fraction, paper.nstep, paper.expert_reset.share, paper.sac.bc_weight) == (None, 1, 0.0, 0.0)
    for task in table1_largest:
        recipes = {m: preset("cpu", task, m).to_dict() for m in ("dcct", "dcct-2view", "ferm", "svea-cnn", "svea-vit")}
        for r in recipes.values():  # the method's own strong augmentation is part of the method
            r["svea"].pop("strong")
        learning = {m: {k: v for k, v in r.items() if k not in ("method", "encoder")} for m, r in recipes.items()}
        assert all(r == learning["dcct"] for r in learning.values()), (
            f"the cpu recipe differs between methods on {task}"
        )


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"nstep": 0}, "--nstep must be a positive integer"),
        ({"expert_reset_share": 1.5}, "--expert-reset-share must be in"),
        ({"expert_reset_until": -0.1}, "--expert-reset-until must be in"),
        ({"expert_reset.max_steps": 0}, "--expert-reset-max-steps must be a positive integer"),
        ({"threads": 0}, "--threads must be a positive integer"),
        ({"sac.bc_weight": -1.0}, "bc_weight must be >= 0"),
    ],
)
def test_lever_values_are_checked(overrides, message):
    with pytest.raises(DcctError, match=message):
        preset("cpu").with_overrides(overrides)


def test_her_is_off_in_the_paper_preset_and_on_only_for_state_sac_at_cpu():
    assert preset("paper", "push", "state-sac").her.ratio == 0.0
    assert preset("cpu", "push", "state-sac").her.ratio == 0.8
    assert all(preset(p, "push", m).her.ratio == 0.0 for p in ("paper", "cpu") for m in ("dcct", "ferm"))
    with pytest.raises(DcctError, match="--her-ratio must be in"):
        preset("cpu", "push", "state-sac").with_overrides({"her_ratio": 1.5})


def test_the_pixel_levers_beyond_the_paper_are_off_in_both_presets():
    for name in ("paper", "cpu"):
        for task in TABLE1_TASKS:
            for method in METHODS:
                config = preset(name, task, method)
                assert not config.ibrl.enabled, (name, task, method)
                assert config.goal_marker == "fetch", (name, task, method)
                assert not config.hindsight.rerender and config.hindsight.min_move == 0.0, (name, task, method)


@pytest.mark.slow
def test_exploration_replay_and_augmentation_draw_from_independent_streams():
    from pathlib import Path

    import numpy as np
    import torch

    from dcct.train.build import make_trainer
    from dcct.train.config import preset

    config = preset("cpu", "reach", "ferm").with_overrides(
        {"image_size": 48, "crop_size": 44, "replay_capacity": 100, "sac.hidden_dim": 16, "encoder.cnn_filters": 4}
    )
    trainer = make_trainer(config, Path("unused"), quiet=True)
    explore = trainer.explore_rng.integers(0, 2**62, 8)
    replay = trainer.buffer._rng.integers(0, 2**62, 8)
    assert not np.array_equal(explore, replay), "the replay sampler and exploration share one stream"
    obs = {
        v: torch.zeros(64, 3, 48, 48, dtype=torch.uint8) + torch.arange(48, dtype=torch.uint8) for v in ("eye_to_hand",)
    }
    first = trainer.agent.augment(obs)["eye_to_hand"]
    torch.manual_seed(123)  # the global stream (policy noise) does not move the crops
    trainer.augment_rng.manual_seed(int(np.random.SeedSequence(config.seed).spawn(4)[3].generate_state(1)[0]))
    assert torch.equal(trainer.agent.augment(obs)["eye_to_hand"], first)


def test_a_fields_parts_may_be_joined_by_dots_dashes_or_underscores():
    """`--privileged-critic`, `privileged_critic` and `privileged.critic` name one field, in flags,
    overrides and config files alike, so commands and configs written flat still work."""
    from dcct.commands import parse_overrides

    flags = parse_overrides(["--privileged-critic", "true", "--her.ratio=0.8", "--expert-reset-max-steps", "5"])
    assert flags == {"privileged.critic": True, "her.ratio": 0.8, "expert_reset.max_steps": 5}
    assert parse_overrides(["--encoder.svea-vit-depth", "1", "--sac-batch-size", "32"]) == {
        "encoder.svea_vit.depth": 1,
        "sac.batch_size": 32,
    }
    flat = {**preset("cpu", "push", "dcct").to_dict(), "privileged": {}, "her_ratio": 0.8, "privileged_critic": True}
    config = config_from_dict(json.loads(json.dumps(flat)))
    assert config.privileged.critic and config.her.ratio == 0.8
    asked = preset("cpu", "push", "dcct").with_overrides({**flags, "expert_reset.max_steps": 25})
    assert config.to_dict() == asked.to_dict()
    with pytest.raises(DcctError, match="unknown option --svea.alpha"):
        parse_overrides(["--svea.alpha", "0.4"])
    with pytest.raises(DcctError, match="unknown config field 'svea.alpha'"):
        config_from_dict({"method": "svea-cnn", "svea": {"alpha": 0.3}})


def test_help_config_lists_nested_sections_with_their_own_docstrings():
    lines = {line.split()[0]: line for line in describe_fields().splitlines()}
    assert "svea-vit: 4" in lines["--encoder.svea-vit.depth"]
    assert "CCT-2: 2" in lines["--encoder.transformer.depth"]
    assert "--encoder.embed-dim" not in lines and "--privileged-critic" in lines


def test_both_presets_write_the_methods_wiring_out_and_the_state_oracle_has_none():
    for method in METHODS:
        assert preset("cpu", "reach", method).actor_own_head is True
        assert preset("paper", "reach", method).actor_own_head is True
    assert preset("cpu", "reach", "state-sac").actor_own_head is None
    assert preset("cpu").with_overrides({"actor_own_head": False}).actor_own_head is False
    with pytest.raises(DcctError, match="actor-own-head"):
        preset("cpu", "reach", "state-sac").with_overrides({"actor_own_head": False})


def test_a_saved_config_without_a_wiring_is_read_with_the_wiring_of_its_day():
    """Configs saved before dcct's family took its own actor head hold null (or nothing) there."""
    for saved in ({"method": "dcct", "preset": "cpu", "actor_own_head": None}, {"method": "patch16", "preset": "cpu"}):
        assert config_from_dict(saved).actor_own_head is False
    assert config_from_dict({"method": "ferm", "preset": "cpu", "actor_own_head": None}).actor_own_head is True
    assert config_from_dict({"method": "dcct", "preset": "cpu", "actor_own_head": True}).actor_own_head is True
    assert config_from_dict(preset("cpu", "reach", "dcct").to_dict()).actor_own_head is True
    assert config_from_dict({"method": "state-sac", "preset": "cpu"}).actor_own_head is None


def test_one_precedence_rule_preset_then_file_then_overrides():
    file_values = {"preset": "paper", "task": "push", "steps": 123, "sac": {"batch_size": 32}, "svea_clean_weight": 0.2}
    config = resolve_config("cpu", file_values, {"steps": 7, "sac.batch_size": 16})
    assert config.preset == "cpu" and config.task == "push" and config.image_size == 64  # the named preset wins
    assert config.steps == 7 and config.sac.batch_size == 16  # overrides win over the file
    assert config.svea.clean_weight == 0.2  # a flat spelling in a file works
    assert resolve_config(None, file_values).preset == "paper"  # the file's preset when none is named
    assert resolve_config(None, None, {"method": "ferm"}) == preset("paper", "reach", "ferm")
    assert config_from_dict(config.to_dict()) == config


def test_presets_write_out_each_methods_own_strong_augmentation():
    for name in ("paper", "cpu"):
        assert preset(name, "reach", "dcct").svea.strong == "none"
        assert preset(name, "reach", "svea-cnn").svea.strong == "conv"
        assert preset(name, "push", "state-sac").svea.strong is None
    old = preset("cpu", "reach", "svea-vit").to_dict()
    del old["svea"]["strong"]  # a config saved before the field existed
    assert config_from_dict(old).svea.strong == "conv"
    assert preset("cpu", "reach", "dcct").with_overrides({"svea.strong": "conv,overlay"}).svea.strong == "conv,overlay"


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"method": "svea-cnn", "svea.strong": "none"}, "SVEA because of its strong"),
        ({"method": "dcct", "svea.strong": "blur"}, "unknown strong augmentation"),
        ({"method": "dcct", "svea.strong": "overlay", "saliency": "fine_grained"}, "--saliency spectral_residual"),
        ({"method": "dcct", "svea.strong": "conv", "privileged_critic": True}, "critic reads state"),
        ({"method": "state-sac", "svea.strong": "conv"}, "reads state"),
    ],
)
def test_a_strong_augmentation_the_run_cannot_use_is_refused(overrides, message):
    with pytest.raises(DcctError, match=message):
        resolve_config("cpu", overrides={"task": "push", **overrides})


def test_the_goal_marker_is_checked_and_only_pixel_methods_take_another():
    assert preset("paper", "push").goal_marker == preset("cpu", "push").goal_marker == "fetch"
    assert resolve_config("cpu", overrides={"task": "push", "goal_marker": "visible"}).goal_marker == "visible"
    with pytest.raises(DcctError, match="unknown goal marker"):
        resolve_config("cpu", overrides={"goal_marker": "huge"})
    with pytest.raises(DcctError, match="sees none"):
        resolve_config("cpu", overrides={"task": "push", "method": "state-sac", "goal_marker": "visible"})


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"method": "state-sac", "ibrl.enabled": True}, "the oracle has none"),
        ({"method": "dcct", "ibrl.enabled": True, "privileged_critic": True, "her_ratio": 0.8}, "--privileged-critic"),
        ({"method": "ferm", "ibrl.enabled": True, "demo_episodes": 0}, "clones the demos"),
        ({"method": "dcct", "ibrl.bc_iterations": 0}, "positive integer"),
    ],
)
def test_ibrl_is_refused_where_it_cannot_work(overrides, message):
    with pytest.raises(DcctError, match=message):
        resolve_config("cpu", overrides={"task": "push", **overrides})
