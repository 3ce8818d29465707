"""Fixtures shared by several test modules: the mustard bottle held from below (the
localizer's free space), screenshots of recorded Meshcat replays in headless Chromium, and a
user's object given only by its mesh and YAML."""

import dataclasses
import functools
import json
import shutil
import subprocess
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import trimesh
from matplotlib.image import imread

from handover_drake.localization.euler import euler_zyz_to_matrix
from handover_drake.localization.views import render_view
from handover_drake.objects import ObjectModel, load_object
from handover_drake.station.hand_shapes import HandShapes
from handover_drake.station.hands import HandConfig, HandDirections, behind_palm

HIDDEN = 0.04
"""The bottle's length next to the palm that the fingers and the hand filter hide (m)."""
VIEW_ANGLE = 0.8
"""The camera's angle from the palm normal (rad)."""


@dataclasses.dataclass(frozen=True)
class HeldBottle:
    """The mustard bottle standing on the left palm, seen from 0.5 m, its cloud in H1.

    In H1 the palm faces -z, its face at z = -palm_half_extents[2]; the bottle's axis z_O is
    along the palm normal. The cloud is shifted `bias` towards the palm, as a depth or
    calibration error would.
    """

    obj: ObjectModel
    X_H1O: np.ndarray
    cloud_H1: np.ndarray
    free_space: HandShapes

    def penetration(self, X_H1O: np.ndarray, samples_O: np.ndarray) -> float:
        """The deepest point (m, >= 0) of the surface samples posed at X_H1O in the free space."""
        return self.free_space.penetration(samples_O @ X_H1O[:3, :3].T + X_H1O[:3, 3])


@functools.cache
def _held_bottle(bias: float, seed: int) -> HeldBottle:
    obj = load_object("mustard_bottle")
    hand = HandConfig()
    n = HandDirections.of("left").n
    half_height = obj.mesh.bounds[1, 2]
    X_H1O = np.eye(4)
    X_H1O[:3, :3] = np.diag([1.0, -1.0, -1.0])  # z_O along n = -z_H1
    X_H1O[:3, 3] = (hand.palm_half_extents[2] + half_height) * n
    X_CH1 = np.eye(4)
    X_CH1[:3, :3] = euler_zyz_to_matrix(np.array([0.0, np.pi - VIEW_ANGLE, 0.0])) @ X_H1O[:3, :3].T
    X_CH1[:3, 3] = np.array([0.0, 0.0, 0.5]) - X_CH1[:3, :3] @ X_H1O[:3, 3]
    rng = np.random.default_rng(seed)
    cloud_C = render_view(obj.mesh, X_CH1 @ X_H1O, rng)
    cloud_H1 = (cloud_C - X_CH1[:3, 3]) @ X_CH1[:3, :3]
    height = (cloud_H1 - X_H1O[:3, 3]) @ n
    cloud_H1 = cloud_H1[height > -half_height + HIDDEN] - bias * n
    for array in (X_H1O, cloud_H1):
        array.flags.writeable = False  # shared between tests
    return HeldBottle(obj, X_H1O, cloud_H1, behind_palm(hand, "left", obj.diameter))


@pytest.fixture(scope="session")
def held_bottle() -> Callable[..., HeldBottle]:
    """`held_bottle(bias, seed=0)`: the held bottle with its cloud moved `bias` (m) into the
    palm (one view per (bias, seed), read-only)."""

    def make(bias: float, seed: int = 0) -> HeldBottle:
        return _held_bottle(float(bias), seed)

    return make


class Browser:
    """Debian's headless Chromium with software WebGL, no network and no profile."""

    def __init__(self, executable: str):
        self.executable = executable

    def screenshot(self, html: Path, png: Path) -> None:
        with tempfile.TemporaryDirectory() as profile:
            subprocess.run(
                [
                    self.executable,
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

    def rendered_scene(self, html: Path, png: Path) -> np.ndarray:
        """The RGB screenshot (480 x 640 x 3, floats in [0, 1]) of a recorded replay."""
        self.screenshot(html, png)
        return imread(png)[:, :, :3]

    @staticmethod
    def distinct_colours(image: np.ndarray) -> int:
        return len(np.unique((image * 255).astype(np.uint8).reshape(-1, 3), axis=0))


@pytest.fixture(scope="session")
def browser() -> Browser:
    executable = shutil.which("chromium")
    assert executable is not None, "needs Debian's chromium: make test installs it"
    return Browser(executable)


@pytest.fixture
def user_object(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A tea box given by an STL and a YAML in tmp_path (no candidate file, no localizer model
    on disk); derived files go to the cache tmp_path / "cache"."""
    monkeypatch.setenv("HANDOVER_DRAKE_CACHE", str(tmp_path / "cache"))
    trimesh.creation.box([0.042, 0.075, 0.150]).export(tmp_path / "tea_box.stl")
    path = tmp_path / "tea_box.yaml"
    path.write_text(
        "name: tea_box\nmesh: tea_box.stl\nmass: 0.15\nrgba: [0.1, 0.6, 0.2, 1.0]\n"
        "symmetry: {axis: z, order: 2, flip: true}\n"
    )
    return path


def _refuse_constant(constant: str) -> None:
    raise ValueError(f"{constant} is not JSON")


@pytest.fixture(scope="session")
def strict_loads() -> Callable[[str], object]:
    """json.loads that raises ValueError on NaN, Infinity and -Infinity (RFC 8259 has none;
    Python's json.loads takes them), for the tests of every `--json` output."""
    return lambda text: json.loads(text, parse_constant=_refuse_constant)
