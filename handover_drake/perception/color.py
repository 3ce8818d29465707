"""The per-point colour measure the hand filter (Eq. 2) and the hand registration share."""

import numpy as np


def saturation(colors: np.ndarray) -> np.ndarray:
    """The per-point saturation measure of Eq. 2, (|R-G| + |R-B| + |B-G|) / 3, for RGB 0-255.

    It equals 2/3 (max - min) of the channels: 0 for any grey, 170 for pure red.
    """
    rgb = np.asarray(colors, dtype=float).reshape(-1, 3)
    r, g, b = rgb.T
    return (np.abs(r - g) + np.abs(r - b) + np.abs(b - g)) / 3.0
