"""Where generated artefacts that are not committed go (converted meshes, SDFs).

$HANDOVER_DRAKE_CACHE if set, else $XDG_CACHE_HOME/handover_drake, else
~/.cache/handover_drake.

Several processes (a campaign's workers, parallel tests) may build the same entry at once, so
every file is written under a temporary name and renamed into place (:func:`written_as`): a
reader sees either no file or a whole one.
"""

import contextlib
import os
import tempfile
from collections.abc import Iterator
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


@contextlib.contextmanager
def written_as(path: Path) -> Iterator[Path]:
    """A temporary path beside `path` to write; renamed to `path` when the block succeeds
    (an atomic replace on one file system), removed when it raises. The temporary name keeps
    the suffix, so writers that pick a format from it (trimesh's export) still do."""
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix)
    os.close(handle)
    temporary = Path(name)
    try:
        yield temporary
        os.replace(temporary, path)
    finally:
        temporary.unlink(missing_ok=True)
