"""Fig. 16: the candidates on the posed object, red (worst) to green (best), j* marked.

`save_png` draws with matplotlib in the first hand's frame H1: the object
mesh at X_H1O, each candidate's origin labelled with its index and coloured
by its rank (infeasible ones grey), the selected one in a blue square.
`publish_to_meshcat` shows the same in Meshcat (a triad per candidate).
"""

from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat, Rgba, Sphere
from pydrake.math import RigidTransform

from handover_drake.objects import ObjectModel
from handover_drake.pose_selection.results import PoseSelection


def candidate_colors(selection: PoseSelection) -> np.ndarray:
    """RGB (N, 3): grey when infeasible, else red -> green by rank among the feasible."""
    colors = np.full((len(selection.candidates), 3), 0.6)
    feasible = [j for j in selection.order if selection.candidates[j].feasible]
    for rank, j in enumerate(reversed(feasible)):
        s = rank / max(len(feasible) - 1, 1)
        colors[j] = (1.0 - s, s, 0.0)
    return colors


def save_png(model: ObjectModel, X_H1O: RigidTransform, selection: PoseSelection,
             path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    vertices = model.mesh.vertices @ X_H1O.rotation().matrix().T + X_H1O.translation()
    figure = plt.figure(figsize=(7, 7))
    axes = figure.add_subplot(projection="3d")
    axes.add_collection3d(Poly3DCollection(
        vertices[model.mesh.faces], alpha=0.25, facecolor=(0.7, 0.6, 0.4), edgecolor="none"))
    colors = candidate_colors(selection)
    for c, color in zip(selection.candidates, colors, strict=True):
        p = c.X_H1Oj.translation()
        axes.scatter(*p, color=color, s=40)
        axes.text(*p, f" {c.index}", color=color, fontsize=11, weight="bold")
    if selection.selected >= 0:
        p = selection.candidates[selection.selected].X_H1Oj.translation()
        axes.scatter(*p, marker="s", s=220, facecolors="none", edgecolors="blue", linewidths=2)
    axes.scatter(0, 0, 0, color="black", marker="x", s=60)
    axes.text(0, 0, 0, " H1", color="black")
    span = np.ptp(np.vstack([vertices, [[0, 0, 0]]]), axis=0).max() * 0.8
    center = vertices.mean(axis=0)
    for setter, c in zip((axes.set_xlim, axes.set_ylim, axes.set_zlim), center, strict=True):
        setter(c - span, c + span)
    axes.set_title(f"{model.name}: selected {selection.selected} (blue square)")
    figure.savefig(path, dpi=110)
    plt.close(figure)


def publish_to_meshcat(meshcat: Meshcat, X_WH1: RigidTransform, selection: PoseSelection,
                       prefix: str = "pose_selection") -> None:
    """A sphere per candidate origin at X_WH1 X_H1Oj, coloured as in the PNG; j* larger, blue."""
    colors = candidate_colors(selection)
    meshcat.Delete(prefix)
    for c, color in zip(selection.candidates, colors, strict=True):
        path = f"{prefix}/{c.index:02d}"
        selected = c.index == selection.selected
        meshcat.SetObject(path, Sphere(0.012 if selected else 0.007),
                          Rgba(0, 0, 1, 1) if selected else Rgba(*color, 1.0))
        meshcat.SetTransform(path, X_WH1 @ c.X_H1Oj)
