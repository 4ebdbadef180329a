"""The verdict of an issue-29 probe, by the rule written down before the probes ran.

    python benchmarks/probe_verdict.py EVAL_CSV [EVAL_CSV ...] [--parent PARENT_EVAL_CSV] [--pick] [--out FILE]
        [--plot FILE.png --do-nothing 0.05 [--choices CHOICE_EVAL_CSV ...]]

A probe (dcct on Push, 20 validation episodes an evaluation) counts as a gain if an evaluation
reaches 0.30 by 60K steps, or if its mean over the evaluations at 52K-60K is at least 0.15; it has
no gain once it has run 60K steps without either, and is not judged before that. With `--parent`,
each probe is a choice measured against its parent probe (which copies to keep, which demo
handling): it goes on to 60K only if its mean over 20K-30K beats the parent's over the same steps
by at least 0.10. Every figure is the success at an episode's last step (`success_last`), the
curve's own column; the success at any step is printed beside it. `--plot` draws the curves, the
rule's 0.30 bar and, with `--do-nothing`, the do-nothing rate on the same episodes; `--choices` adds
choice probes to the figure only, marked unfinished only while short of the 30K they are meant to run. `--pick` names
the probe whose configuration the 100K test run takes: of the probes given, the gain with the highest
mean at 52K-60K (two gains: their combination is probed first), or, when none gains, the probe with
the highest mean there, a lever that did not leave the floor; nothing while any is unjudged.
"""

from __future__ import annotations

import argparse
import json
import re
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from dcct.errors import DcctError
from dcct.experiments.figures import SeedCurve, seed_curves_figure
from dcct.train.run_logs import read_rows


@dataclass(frozen=True)
class ProbeRule:
    """The thresholds of the rule; the defaults are the ones written down for issue 29."""

    reach: float = 0.30  # an evaluation at or above this, by `horizon` steps, is a gain
    horizon: int = 60_000  # a probe is judged at this step
    window: tuple[int, int] = (52_000, 60_000)  # ... by its mean over these steps (inclusive)
    window_mean: float = 0.15
    choice_window: tuple[int, int] = (20_000, 30_000)  # a choice is compared with its parent here
    choice_margin: float = 0.10


ISSUE_29 = ProbeRule()


@dataclass(frozen=True)
class Curve:
    name: str
    steps: list[int]
    success_last: list[float]
    success_any: list[float]

    @property
    def last_step(self) -> int:
        return self.steps[-1]

    def mean(self, window: tuple[int, int], column: str = "success_last") -> float | None:
        values = [v for s, v in zip(self.steps, getattr(self, column), strict=True) if window[0] <= s <= window[1]]
        return sum(values) / len(values) if values else None


def load_curve(path: Path) -> Curve:
    rows = read_rows(path)
    if not rows:
        raise DcctError(f"{path} has no evaluations yet; pass the eval.csv of a probe that has run")
    try:
        steps = [int(float(r["step"])) for r in rows]
        last = [float(r["success_last"]) for r in rows]
        any_ = [float(r["success_any"]) for r in rows]
    except (KeyError, TypeError, ValueError):
        need = "step, success_last, success_any"
        raise DcctError(f"{path} is not an eval.csv (needs {need}); pass a run's eval.csv") from None
    name = path.name.removesuffix("_eval.csv").removesuffix(".csv")
    return Curve(name, steps, last, any_)


def judge(curve: Curve, rule: ProbeRule = ISSUE_29) -> dict[str, object]:
    """The probe's figures and its verdict: "gain", "no gain" or "not judged (ran to N steps)"."""
    within = [(v, s) for s, v in zip(curve.steps, curve.success_last, strict=True) if s <= rule.horizon]
    any_within = [v for s, v in zip(curve.steps, curve.success_any, strict=True) if s <= rule.horizon]
    best, best_step = max(within, key=lambda vs: (vs[0], -vs[1])) if within else (0.0, 0)
    window_mean = curve.mean(rule.window)
    finished = curve.last_step >= rule.horizon
    if best >= rule.reach:
        verdict = "gain"
    elif finished:
        verdict = "gain" if window_mean is not None and window_mean >= rule.window_mean else "no gain"
    else:
        verdict = f"not judged (ran to {curve.last_step} steps)"
    return {
        "probe": curve.name,
        "steps_run": curve.last_step,
        "best_success_last": best,
        "best_at_step": best_step,
        "best_success_any": max(any_within, default=0.0),
        "window": list(rule.window),
        "window_mean_last": window_mean,
        "window_mean_any": curve.mean(rule.window, "success_any"),
        "verdict": verdict,
    }


def judge_choice(curve: Curve, parent: Curve, rule: ProbeRule = ISSUE_29) -> dict[str, object]:
    """A choice against its parent over the same steps: "goes on to 60K", "parent's choice stands",
    or "not judged" while either has not reached the window's end."""
    mine, theirs = curve.mean(rule.choice_window), parent.mean(rule.choice_window)
    end = rule.choice_window[1]
    if curve.last_step < end or parent.last_step < end or mine is None or theirs is None:
        verdict = f"not judged (needs both to reach {end} steps)"
    elif mine - theirs >= rule.choice_margin:
        verdict = f"goes on to {rule.horizon} steps"
    else:
        verdict = "parent's choice stands"
    return {
        "probe": curve.name,
        "parent": parent.name,
        "window": list(rule.choice_window),
        "mean_last": mine,
        "parent_mean_last": theirs,
        "verdict": verdict,
    }


def pick_test_run(probes: list[dict[str, object]]) -> dict[str, object]:
    """Which judged probe's configuration the 100K test run takes, by the rule (`judge`'s rows in; a tie
    goes to the first given)."""

    def mean(row: dict[str, object]) -> float:
        value = row["window_mean_last"]
        return value if isinstance(value, float) else -1.0

    unjudged = [str(r["probe"]) for r in probes if r["verdict"] not in ("gain", "no gain")]
    if unjudged:
        return {"pick": None, "why": f"not decided: {', '.join(unjudged)} not judged yet"}
    gains = sorted((r for r in probes if r["verdict"] == "gain"), key=mean, reverse=True)
    if len(gains) >= 2:
        names = " + ".join(str(r["probe"]) for r in gains[:2])
        return {"pick": None, "why": f"two gains: probe their combination first ({names})"}
    if gains:
        return {"pick": gains[0]["probe"], "why": "the one gain", "window_mean_last": gains[0]["window_mean_last"]}
    best = max(probes, key=mean)
    return {
        "pick": best["probe"],
        "why": "no probe gains: the highest mean at the window's steps, a lever that did not leave the floor",
        "window_mean_last": best["window_mean_last"],
    }


def plot_curves(
    curves: list[Curve],
    path: Path,
    do_nothing: float | None,
    rule: ProbeRule = ISSUE_29,
    choices: tuple[Curve, ...] = (),
) -> Figure:
    """Each probe's success at the last step against env steps, one line each (a probe is one seed,
    read from its name's `_s<seed>`), with the rule's bar. A probe short of the rule's horizon is
    marked unfinished; a choice probe, which is meant to stop at the end of the choice window, only
    while short of that."""
    lines = []
    meant_to = [(c, rule.horizon) for c in curves] + [(c, rule.choice_window[1]) for c in choices]
    for c, end in meant_to:
        named = re.search(r"_s(\d+)$", c.name)
        probe, seed = (c.name[: named.start()], int(named[1])) if named else (c.name, 0)
        finished = c.last_step >= end
        lines.append(SeedCurve(probe, seed, np.asarray(c.steps), np.asarray(c.success_last), finished))
    title = f"dcct on Push, probes on the validation episodes (grey: the rule's bar, {rule.reach:.2f})"
    return seed_curves_figure(lines, path, title, do_nothing=do_nothing, bar=rule.reach)


def _fmt(value: object) -> str:
    return f"{value:.3f}" if isinstance(value, float) else str(value)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("curves", nargs="+", type=Path, help="probes' eval.csv files")
    parser.add_argument("--parent", type=Path, default=None, help="the parent probe's eval.csv, to judge a choice")
    parser.add_argument("--pick", action="store_true", help="name the probe whose configuration the test run takes")
    parser.add_argument("--out", type=Path, default=None, help="also write the verdicts as JSON here")
    parser.add_argument("--plot", type=Path, default=None, help="also draw the curves into this PNG")
    parser.add_argument("--do-nothing", type=float, default=None, help="the do-nothing rate to draw on --plot")
    parser.add_argument(
        "--choices", nargs="+", type=Path, default=[], help="choice probes' eval.csv files, drawn on --plot only"
    )
    args = parser.parse_args()
    try:
        curves = [load_curve(p) for p in args.curves]
        parent = load_curve(args.parent) if args.parent else None
        choice_curves = tuple(load_curve(p) for p in args.choices)
    except DcctError as exc:
        raise SystemExit(f"error: {exc}") from None
    probes = [judge(c, ISSUE_29) for c in curves]
    choices = [judge_choice(c, parent, ISSUE_29) for c in curves] if parent is not None else []
    for row in probes + choices:
        print(" ".join(f"{k}={_fmt(v)}" for k, v in row.items() if k != "window"))
    results: dict[str, object] = {"rule": asdict(ISSUE_29), "probes": probes}
    if choices:
        results["choices"] = choices
    if args.pick:
        results["test_run"] = pick = pick_test_run(probes)
        print(" ".join(f"{k}={_fmt(v)}" for k, v in pick.items()))
    if args.out:
        args.out.write_text(json.dumps(results, indent=2) + "\n")
    if args.plot:
        plot_curves(curves, args.plot, args.do_nothing, choices=choice_curves)


if __name__ == "__main__":
    main()
