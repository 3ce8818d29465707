"""Confidence intervals of the campaigns' success rates (docs/references.md, "Wilson score
interval")."""

import math

Z_95 = 1.959963984540054
"""The two-sided 95 % quantile of the standard normal distribution."""


def wilson_interval(successes: int, trials: int, z: float = Z_95) -> tuple[float, float]:
    """The Wilson score interval [low, high] of a success probability from `successes` of
    `trials` Bernoulli trials at normal quantile `z` (95 % by default); it stays inside [0, 1]
    and is not empty at 0 or `trials` successes, unlike the normal approximation."""
    if trials < 1 or not 0 <= successes <= trials:
        raise ValueError(f"need 0 <= successes <= trials and trials >= 1, got "
                         f"{successes}/{trials}")
    p, n, z2 = successes / trials, trials, z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z / (1 + z2 / n) * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    low = 0.0 if successes == 0 else centre - half
    high = 1.0 if successes == trials else centre + half
    return low, high


def sign_test(wins: int, losses: int) -> float:
    """The two-sided exact sign test's p-value of `wins` against `losses` paired trials that
    changed (ties left out): twice the smaller binomial(n, 1/2) tail, at most 1; 1 when
    nothing changed. It asks only whether a paired change goes one way more than chance."""
    if wins < 0 or losses < 0:
        raise ValueError(f"need wins, losses >= 0, got {wins}, {losses}")
    n = wins + losses
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, k) for k in range(min(wins, losses) + 1)) / 2.0 ** n
    return min(1.0, 2.0 * tail)
