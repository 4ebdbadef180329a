"""How results name a run: the method, then each lever's label (`TrainConfig.results_name`)."""

from __future__ import annotations

from typing import Any

from dcct.commands import parse_overrides
from dcct.train.config import config_from_dict, resolve_config


def named(method: str, overrides: dict[str, Any]) -> str:
    """The results name of a cpu-recipe run of `method` with `overrides`, also as its saved config reads."""
    config = resolve_config("cpu", None, {**overrides, "method": method})
    assert config_from_dict(config.to_dict()).results_name == config.results_name
    return config.results_name


def test_a_run_is_named_by_what_it_was_built_with():
    assert named("dcct", parse_overrides(["--privileged-critic", "true", "--her-ratio", "0.8"])) == "dcct-asym"
    assert named("dcct", parse_overrides(["--svea.strong", "conv,overlay"])) == "dcct-aug"
    fast = ["--privileged-critic", "true", "--privileged-actor-demo-rows", "8", "--multisample", "0"]
    assert named("dcct", parse_overrides(fast)) == "dcct-asym-demo8-ms0"
    assert named("dcct", {"privileged_critic": True, "privileged_actor_demo_rows": None, "multisample": 4}) == (
        "dcct-asym"
    )
    assert named("svea-cnn", parse_overrides(["--svea.strong", "conv"])) == "svea-cnn"
    assert named("svea-cnn", {"svea": {"strong": "overlay"}}) == "svea-cnn-aug"
    assert named("dcct", {"svea": {"strong": "none"}, "privileged_critic": False}) == "dcct"
    both = parse_overrides(["--ibrl.enabled", "true", "--goal-marker", "visible"])
    assert named("dcct", both) == "dcct-ibrl-marker"
    uniform = parse_overrides(["--ibrl.enabled", "true", "--demo-fraction", "none"])
    assert named("dcct", uniform) == "dcct-ibrl-uniform"
    assert named("dcct", {"ibrl": {"enabled": True}, "demo_fraction": 0.5}) == "dcct-ibrl"
    her = ["--hindsight-rerender", "true", "--hindsight-strategy", "future", "--goal-marker", "visible"]
    assert named("dcct", parse_overrides(her)) == "dcct-her-future-marker"
    moved = parse_overrides([*her, "--hindsight-min-move", "0.05"])
    assert named("dcct", moved) == "dcct-her-future-move-marker"
    final = {"hindsight_rerender": True, "hindsight_strategy": "final", "hindsight_min_move": 0.0}
    assert named("dcct", final) == "dcct-her"
    marked = parse_overrides(["--privileged-critic", "true", "--goal-marker", "visible"])
    assert named("dcct", marked) == "dcct-asym-marker"
    rows = parse_overrides(
        ["--privileged-critic", "true", "--privileged-actor-rows", "all", "--goal-marker", "visible"]
    )
    assert named("dcct", rows) == "dcct-asym-allrows-marker"
    taught = parse_overrides(["--privileged-critic", "true", "--privileged-distill-weight", "1.0"])
    assert named("dcct", taught) == "dcct-asym-distill"
    assert named("dcct", {"privileged_critic": True, "privileged_distill_weight": 0.0}) == "dcct-asym"
    aux = parse_overrides(
        ["--privileged-critic", "true", "--privileged-actor-rows", "all", "--privileged-aux-weight", "1"]
    )
    assert named("dcct", aux) == "dcct-asym-allrows-aux"
    assert named("dcct", {"privileged_critic": True, "privileged_actor_rows": "unrelabelled"}) == "dcct-asym"
