"""The divergence guard on a real agent: NaN losses, gradients and parameters are caught."""

from __future__ import annotations

import pytest
import torch

from dcct.agents.factory import make_agent
from dcct.methods import METHODS
from dcct.models.config import EncoderConfig
from dcct.train.guard import MAX_RETURN, DivergenceGuard, OverestimationWatch, TrainingDiverged, overestimation_warning


def _agent():
    return make_agent(
        METHODS["cnn-only"], 48, 44, 4, "cpu", encoder_config=EncoderConfig(cnn_filters=4), actor_own_head=True
    )


def test_a_healthy_agent_passes_and_finite_metrics_pass():
    guard = DivergenceGuard(_agent())
    guard.check_state("now")
    guard.check_metrics({"critic_loss": 1.0, "q1": -3.0}, "now")


@pytest.mark.parametrize("value", [float("nan"), float("inf"), float("-inf")])
def test_a_non_finite_metric_names_itself(value):
    with pytest.raises(TrainingDiverged, match=f"at step 7: actor_loss is {value}"):
        DivergenceGuard.check_metrics({"critic_loss": 1.0, "actor_loss": value}, "at step 7")


def test_a_nan_parameter_is_caught():
    agent = _agent()
    guard = DivergenceGuard(agent)
    with torch.no_grad():
        agent.actor.trunk[0].weight[3, 1] = float("nan")
    with pytest.raises(TrainingDiverged, match="a parameter or optimizer state is NaN"):
        guard.check_state("by step 5")


def test_an_infinite_gradient_is_caught_through_the_optimizer_hook():
    agent = _agent()
    guard = DivergenceGuard(agent)
    agent.alpha_optimizer.zero_grad()
    agent.log_alpha.grad = torch.tensor(float("inf"))
    agent.alpha_optimizer.step()
    with pytest.raises(TrainingDiverged, match="a gradient norm of alpha_optimizer is NaN or infinite"):
        guard.check_state("by step 9")


def test_a_mean_q_above_the_largest_return_is_reported_once():
    watch = OverestimationWatch()
    assert watch.check(-28.0, 1000) is None and watch.check(None, 1100) is None
    assert watch.check(MAX_RETURN + 0.5, 1200) is None  # within the margin: noise
    warning = watch.check(22.3, 32000)
    assert warning is not None and "+22.3 at step 32000" in warning and "--sac.clip-target-q true" in warning
    assert watch.check(30.0, 33000) is None
    assert overestimation_warning(float("nan"), 1) is None  # non-finite values are the guard's
