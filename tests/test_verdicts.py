"""The explainer's verdict rules fed constructed intervals on each side of every threshold (docs/explain.md)."""

from __future__ import annotations

import math

import pytest

from sparq_replay.explain.verdicts import PLATEAU_RISE, parity_broken, placement_verdict, plateau
from sparq_replay.stats.intervals import MARGIN, judge

E = 1e-9
NAN = math.nan


@pytest.mark.parametrize(("mean", "low", "high", "kind"), [
    (0.15, 0.02, 0.28, "better"),                        # the estimate clears the margin, the interval does not
    (0.2, MARGIN + E, 0.3, "better by more than the margin"),  # the interval's low end clears the margin
    (0.2, MARGIN, 0.3, "better"),                        # the low end at the margin: not shown to be more
    (MARGIN - E, E, 0.2, "better"),
    (0.15, -E, 0.3, "undecided"),                        # touches zero: not significant, reaches past the margin
    (0.05, -0.01, 0.09, "equivalent"),                   # spans zero, inside the margin
    (0.05, -0.01, MARGIN, "undecided"),                  # reaches the margin
    (-0.05, -MARGIN, 0.01, "undecided"),
    (-0.05, -MARGIN + E, 0.01, "equivalent"),
    (-0.05, -0.09, -E, "worse"),
    (-MARGIN, -0.2, -E, "worse"),                        # the estimate at the margin, the interval not past it
    (-0.2, -0.3, -MARGIN - E, "worse by more than the margin"),
    (-0.2, -0.3, -MARGIN, "worse"),
    (-0.22, -0.28, -0.16, "worse by more than the margin"),
    (0.3, NAN, NAN, "too few seeds"),
])
def test_judge_on_each_side_of_every_threshold(mean, low, high, kind):
    assert judge(mean, low, high).kind == kind


def test_the_quick_logs_numbers_are_no_longer_called_a_matter_of_indifference():
    """The case the issue quotes: at 209 labels, sparq - random = -0.10 [-0.18, -0.02], uncertainty - random =
    -0.22 [-0.28, -0.16]; the old template said 'where the queries go hardly matters'."""
    causal = {"sparq": judge(-0.10, -0.18, -0.02), "uncertainty": judge(-0.22, -0.28, -0.16)}
    sentence = placement_verdict(judge(0.02, -0.03, 0.07), causal)
    assert "hardly matters" not in sentence
    assert sentence.startswith("No causal policy beats random, and sparq and uncertainty do significantly worse")
    assert "even hindsight placement is within 0.1 of random" in sentence


def test_placement_says_hardly_matters_only_when_every_interval_is_inside_the_margin():
    inside = judge(0.01, -0.05, 0.06)
    assert "hardly matters" in placement_verdict(inside, {"sparq": inside, "uncertainty": inside})
    past = judge(0.01, -0.05, MARGIN + E)
    assert "hardly matters" not in placement_verdict(inside, {"sparq": inside, "uncertainty": past})
    assert "hardly matters" not in placement_verdict(past, {"sparq": inside, "uncertainty": inside})
    better = placement_verdict(judge(0.2, 0.11, 0.3), {"sparq": judge(0.12, 0.02, 0.2), "uncertainty": inside})
    assert better.startswith("Sparq beats random") and "would gain more than 0.1" in better
    undecided = placement_verdict(judge(0.0, -0.2, 0.2), {"sparq": judge(0.0, -0.2, 0.2)})
    assert "No causal policy is told apart" in undecided and "not resolved" in undecided
    assert "no ceiling" in placement_verdict(judge(-0.1, -0.2, -0.05), {"sparq": inside})


@pytest.mark.parametrize(("mean", "low", "high", "reached"), [
    (0.01, -0.02, PLATEAU_RISE - E, True),
    (0.01, -0.02, PLATEAU_RISE, False),   # the upper end must be below the threshold, not at it
    (0.08, 0.03, 0.13, False),            # still rising
    (0.0, NAN, NAN, False),               # one seed never shows a plateau
])
def test_plateau_is_reached_only_when_the_last_rise_is_shown_small(mean, low, high, reached):
    p = plateau(mean, low, high)
    assert p.reached is reached
    assert ("a lower bound, not a plateau" in p.text(419)) is not reached


def test_parity_breaks_only_for_a_causal_policy_better_by_the_margin_with_an_interval_above_zero():
    assert parity_broken({"sparq": judge(0.2, 0.11, 0.3)}) == ["sparq"]
    assert parity_broken({"sparq": judge(0.15, 0.01, 0.3)}) == []    # the estimate clears the margin, the interval not
    assert parity_broken({"sparq": judge(0.15, -0.01, 0.3)}) == []   # interval includes zero
    assert parity_broken({"sparq": judge(0.09, 0.01, 0.2)}) == []    # significant, under the margin
    assert parity_broken({"sparq": judge(-0.2, -0.3, -0.1)}) == []   # doing worse than random keeps it on top
