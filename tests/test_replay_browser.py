"""A recorded Meshcat replay renders in a real headless Chromium (Debian's chromium)."""

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


class TestReplayInBrowser:
    def test_station_replay_renders(self, tmp_path: Path, browser) -> None:
        html = tmp_path / "replay.html"
        result = subprocess.run(
            [sys.executable, "-m", "handover_drake.cli", "sim", "--duration", "0.2",
             "--record", str(html)],
            capture_output=True, text=True, cwd=REPO,
        )
        assert result.returncode == 0, result.stderr
        image = browser.rendered_scene(html, tmp_path / "replay.png")
        assert image.shape == (480, 640, 3)
        # The canvas shows the scene: many colours, and the iCub's red covers real area.
        assert browser.distinct_colours(image) > 200
        red = (image[:, :, 0] > 0.5) & (image[:, :, 1] < 0.3) & (image[:, :, 2] < 0.3)
        assert red.sum() > 500
