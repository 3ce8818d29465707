"""Where generated artefacts that are not committed go (converted meshes, SDFs).

$HANDOVER_DRAKE_CACHE if set, else $XDG_CACHE_HOME/handover_drake, else
~/.cache/handover_drake.
"""

import os
from pathlib import Path


def cache_dir(*parts: str) -> Path:
    """The cache folder joined with `parts`, created if missing."""
    root = os.environ.get("HANDOVER_DRAKE_CACHE")
    if root is None:
        xdg = os.environ.get("XDG_CACHE_HOME", str(Path.home() / ".cache"))
        root = str(Path(xdg) / "handover_drake")
    path = Path(root).joinpath(*parts)
    path.mkdir(parents=True, exist_ok=True)
    return path
