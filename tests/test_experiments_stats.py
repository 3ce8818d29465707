"""The Wilson score interval of the campaigns' success rates, and the paired sign test."""

import math

import pytest

from handover_drake.experiments.stats import Z_95, sign_test, wilson_interval


@pytest.mark.parametrize(("wins", "trials", "low", "high"), [
    (10, 10, 0.722467, 1.0),
    (0, 10, 0.0, 0.277533),
    (5, 10, 0.236593, 0.763407),
    (9, 10, 0.595850, 0.982124),
    (19, 20, 0.763869, 0.991119),
    (20, 20, 0.838875, 1.0),
])
def test_known_values(wins, trials, low, high):
    assert wilson_interval(wins, trials) == pytest.approx((low, high), abs=1e-6)


def test_closed_forms_at_the_ends():
    """All or none of n trials: the bound is n / (n + z^2) or z^2 / (n + z^2), exactly."""
    z2 = Z_95 ** 2
    for n in (1, 7, 20, 120):
        assert wilson_interval(n, n) == (pytest.approx(n / (n + z2), rel=1e-12), 1.0)
        assert wilson_interval(0, n) == (0.0, pytest.approx(z2 / (n + z2), rel=1e-12))


def test_symmetric_and_narrowing():
    """k of n mirrors n - k of n, and more trials at the same rate give a narrower interval."""
    low, high = wilson_interval(3, 17)
    assert wilson_interval(14, 17) == pytest.approx((1 - high, 1 - low), abs=1e-12)
    widths = [math.fsum([-a, b]) for a, b in (wilson_interval(9 * k, 10 * k) for k in (1, 2, 4))]
    assert widths[0] > widths[1] > widths[2]


def test_z_is_the_normal_quantile():
    assert 0.5 * (1 + math.erf(Z_95 / math.sqrt(2))) == pytest.approx(0.975, abs=1e-12)


@pytest.mark.parametrize(("wins", "trials"), [(1, 0), (-1, 5), (6, 5)])
def test_impossible_counts_raise(wins, trials):
    with pytest.raises(ValueError, match="successes <= trials"):
        wilson_interval(wins, trials)


@pytest.mark.parametrize(("wins", "losses", "p"), [
    (9, 4, 2 * 1093 / 8192), (4, 9, 2 * 1093 / 8192), (6, 0, 2 / 64), (0, 5, 2 / 32),
    (3, 3, 1.0), (0, 0, 1.0), (1, 0, 1.0)])
def test_the_sign_test_is_twice_the_smaller_binomial_tail(wins, losses, p):
    assert sign_test(wins, losses) == pytest.approx(p, rel=1e-12)


def test_negative_counts_raise():
    with pytest.raises(ValueError, match="need wins, losses >= 0"):
        sign_test(-1, 3)
