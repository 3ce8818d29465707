"""Screenshots of recorded Meshcat replays in Debian's headless Chromium (for the tests)."""

import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
from matplotlib.image import imread

CHROMIUM = shutil.which("chromium")


def screenshot(html: Path, png: Path) -> None:
    """Headless Chromium with software WebGL; no network, no profile."""
    with tempfile.TemporaryDirectory() as profile:
        subprocess.run(
            [
                CHROMIUM,
                "--headless",
                "--no-sandbox",
                "--use-angle=swiftshader",
                "--enable-unsafe-swiftshader",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                f"--user-data-dir={profile}",
                "--window-size=640,480",
                "--virtual-time-budget=15000",
                f"--screenshot={png}",
                html.as_uri(),
            ],
            check=True,
            capture_output=True,
            timeout=120,
        )


def rendered_scene(html: Path, png: Path) -> np.ndarray:
    """The RGB screenshot (480 x 640 x 3, floats) of a replay; asserts Chromium exists."""
    assert CHROMIUM is not None, "needs Debian's chromium: make test installs it"
    screenshot(html, png)
    return imread(png)[:, :, :3]


def distinct_colours(image: np.ndarray) -> int:
    return len(np.unique((image * 255).astype(np.uint8).reshape(-1, 3), axis=0))
