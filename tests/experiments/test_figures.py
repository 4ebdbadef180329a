"""The plotting rules every figure follows: PRIVILEGED in the legend of a privileged-state run, one
colour per method across figures, a do-nothing line, and intervals only over 3 seeds or more."""

from __future__ import annotations

import numpy as np
from matplotlib.collections import PolyCollection
from matplotlib.colors import to_hex

from dcct.experiments.figures import (
    METHOD_COLOURS,
    SeedCurve,
    legend_label,
    method_colour,
    seed_band,
    seed_curves_figure,
)
from dcct.methods import ALL_METHODS

STEPS = np.arange(0, 5000, 1000)


def curve(method: str, seed: int, offset: float) -> SeedCurve:
    return SeedCurve(method, seed, STEPS, np.clip(np.linspace(0, 0.9, STEPS.size) + offset, 0, 1))


def legend(fig) -> list[str]:
    return [t.get_text() for t in fig.axes[0].get_legend().get_texts()]


def line_colours(fig) -> dict[str, str]:
    return {line.get_label(): to_hex(line.get_color()) for line in fig.axes[0].get_lines()}


def test_every_method_has_its_own_colour():
    assert set(ALL_METHODS) <= set(METHOD_COLOURS)
    assert len(set(METHOD_COLOURS.values())) == len(METHOD_COLOURS)
    # A label that is no method takes a colour no method has, by its place among the sweep's labels.
    labels = ["0 iters", "dcct", "100 iters"]
    extras = {method_colour(label, labels) for label in ("0 iters", "100 iters")}
    assert len(extras) == 2 and not extras & set(METHOD_COLOURS.values())


def test_variants_without_a_colour_of_their_own_are_told_apart(tmp_path):
    fig = seed_curves_figure(
        [curve("dcct-asym", 0, 0), curve("dcct-asym-allrows-aux-marker", 0, 0.1), curve("dcct", 0, 0.2)],
        tmp_path / "c.png",
        "t",
    )
    colours = [colour for label, colour in line_colours(fig).items() if not label.startswith("_")]
    assert len(colours) == 3 and len(set(colours)) == 3


def test_privileged_runs_say_so_in_the_legend(tmp_path):
    fig = seed_curves_figure([curve("dcct", 0, 0), curve("state-sac", 0, 0.1)], tmp_path / "c.png", "t", 0.05)
    texts = legend(fig)
    assert [t for t in texts if "state-sac" in t] == ["state-sac (s0) (PRIVILEGED)"]
    assert not any("PRIVILEGED" in t for t in texts if "state-sac" not in t)
    assert legend_label("ferm") == "ferm"
    assert legend_label("dcct-asym") == "dcct-asym (PRIVILEGED TRAINING)"
    assert legend_label("dcct-asym-allrows-aux-marker", "x s0") == "x s0 (PRIVILEGED TRAINING)"
    assert legend_label("dcct-2view-aug") == "dcct-2view-aug"  # no dash-separated `asym` part
    assert (tmp_path / "c.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_method_keeps_its_colour_across_figures(tmp_path):
    one = seed_curves_figure([curve("ferm", 0, 0), curve("dcct", 0, 0)], tmp_path / "a.png", "a")
    two = seed_curves_figure(
        [curve("dcct", 0, 0), curve("cnn-only", 0, 0), curve("ferm", 1, 0)], tmp_path / "b.png", "b"
    )
    dcct = [to_hex(c) for f in (one, two) for label, c in line_colours(f).items() if label.startswith("dcct")]
    ferm = [to_hex(c) for f in (one, two) for label, c in line_colours(f).items() if label.startswith("ferm")]
    assert len(set(dcct)) == 1 and len(set(ferm)) == 1 and dcct[0] != ferm[0]
    assert dcct[0] == to_hex(METHOD_COLOURS["dcct"])


def test_success_plots_draw_the_do_nothing_line(tmp_path):
    fig = seed_curves_figure([curve("dcct", 0, 0)], tmp_path / "c.png", "t", do_nothing=0.05)
    assert "doing nothing (zero actions): 0.05" in legend(fig)
    flat = [line for line in fig.axes[0].get_lines() if line.get_label().startswith("doing nothing")]
    assert np.allclose(flat[0].get_ydata(), 0.05)
    assert not any(
        t.startswith("doing nothing")
        for t in legend(seed_curves_figure([curve("dcct", 0, 0)], tmp_path / "d.png", "t"))
    )


def test_two_seeds_draw_their_range_not_an_interval(tmp_path):
    scores = np.array([[0.0, 0.2, 0.6], [0.2, 0.4, 1.0]])
    mean, band, name = seed_band(scores)
    assert name == "range of 2 seeds"
    np.testing.assert_allclose(band, [[0.0, 0.2, 0.6], [0.2, 0.4, 1.0]])
    np.testing.assert_allclose(mean, [0.1, 0.3, 0.8])
    assert seed_band(scores[:1])[1] is None
    fig = seed_curves_figure([curve("dcct", 0, 0), curve("dcct", 1, 0.1)], tmp_path / "c.png", "t")
    assert legend(fig) == ["dcct (s0, s1; mean, band: range of 2 seeds)"]
    (fill,) = [c for c in fig.axes[0].collections if isinstance(c, PolyCollection)]
    ys = fill.get_paths()[0].vertices[:, 1]
    assert np.isclose(ys.max(), 1.0) and np.isclose(ys.min(), 0.0)


def test_three_seeds_draw_a_confidence_interval():
    rng = np.random.default_rng(0)
    scores = rng.uniform(0, 1, size=(3, 4))
    mean, band, name = seed_band(scores)
    assert name == "95% CI"
    assert np.all(band[0] <= mean + 1e-9) and np.all(mean <= band[1] + 1e-9)
    assert np.all(band[0] >= scores.min(axis=0) - 1e-9) and np.all(band[1] <= scores.max(axis=0) + 1e-9)
