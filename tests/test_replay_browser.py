"""A recorded Meshcat replay renders in a real headless Chromium (Debian's chromium)."""

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from matplotlib.image import imread

REPO = Path(__file__).resolve().parent.parent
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


class TestReplayInBrowser:
    def test_station_replay_renders(self, tmp_path: Path) -> None:
        assert CHROMIUM is not None, "needs Debian's chromium: make test installs it"
        html = tmp_path / "replay.html"
        result = subprocess.run(
            [sys.executable, "-m", "handover_drake.cli", "sim", "--duration", "0.2",
             "--record", str(html)],
            capture_output=True, text=True, cwd=REPO,
        )
        assert result.returncode == 0, result.stderr
        png = tmp_path / "replay.png"
        screenshot(html, png)
        image = imread(png)[:, :, :3]
        assert image.shape == (480, 640, 3)
        # The canvas shows the scene: many colours, and the iCub's red covers real area.
        colours = np.unique((image * 255).astype(np.uint8).reshape(-1, 3), axis=0)
        assert len(colours) > 200
        red = (image[:, :, 0] > 0.5) & (image[:, :, 1] < 0.3) & (image[:, :, 2] < 0.3)
        assert red.sum() > 500
