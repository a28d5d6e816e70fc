"""rliable's measures as the package calls them: known answers, seeded intervals."""

from __future__ import annotations

import math

import pytest

from sparq_replay.stats.aggregate import iqm, performance_profiles, probability_of_improvement


def test_the_interquartile_mean_trims_a_quarter_each_side():
    values = [0.0, 0.1, 0.5, 0.6, 0.7, 0.8, 1.0, 1.0]  # the middle four: 0.5, 0.6, 0.7, 0.8
    point, low, high = iqm(values)
    assert point == pytest.approx(0.65) and low <= point <= high
    assert iqm(values) == (point, low, high)  # seeded: the same runs, the same interval
    assert math.isnan(iqm([0.4])[1]) and iqm([0.4])[0] == 0.4


def test_the_probability_of_improvement_counts_pairs_and_ties_half():
    assert probability_of_improvement([0.9, 0.8], [0.1, 0.2])[0] == 1.0
    assert probability_of_improvement([0.5, 0.5], [0.5, 0.5])[0] == 0.5
    point, low, high = probability_of_improvement([0.8, 0.9, 0.89], [0.94, 0.83, 0.95])
    assert point == pytest.approx(2 / 9) and 0.0 <= low <= point <= high <= 1.0


def test_a_performance_profile_is_the_share_of_runs_above_each_threshold():
    rows = performance_profiles({"a": [0.2, 0.6, 0.9, 1.0]}, [0.5, 0.95])
    assert [(r["tau"], r["share"]) for r in rows] == [(0.5, 0.75), (0.95, 0.25)]
    assert all(r["low"] <= r["share"] <= r["high"] for r in rows)
