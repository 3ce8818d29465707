"""The cache: where it lives, and whole files only, even when processes race to build one."""

import multiprocessing
from pathlib import Path

import pytest

from handover_drake.cache import cache_dir, written_as


class TestCacheDir:
    def test_the_environment_variable_names_the_root(self, tmp_path, monkeypatch):
        monkeypatch.setenv("HANDOVER_DRAKE_CACHE", str(tmp_path / "root"))
        path = cache_dir("objects", "box")
        assert path == tmp_path / "root" / "objects" / "box"
        assert path.is_dir()


class TestWrittenAs:
    def test_the_file_appears_only_when_the_block_ends(self, tmp_path):
        target = tmp_path / "sub" / "model.urdf"
        with written_as(target) as temporary:
            temporary.write_text("<robot/>")
            assert not target.exists()
            assert temporary.parent == target.parent
            assert temporary.suffix == ".urdf"
        assert target.read_text() == "<robot/>"
        assert list(target.parent.iterdir()) == [target]

    def test_a_failed_write_leaves_nothing(self, tmp_path):
        target = tmp_path / "model.sdf"
        with pytest.raises(RuntimeError), written_as(target) as temporary:
            temporary.write_text("<sdf")
            raise RuntimeError("writer failed")
        assert list(tmp_path.iterdir()) == []

    def test_racing_writers_leave_one_whole_file(self, tmp_path):
        target = tmp_path / "mesh.obj"
        texts = [f"{k}\n" * 200_000 for k in range(4)]
        with multiprocessing.get_context("spawn").Pool(4) as pool:
            pool.starmap(_write, [(target, text) for text in texts])
        assert target.read_text() in texts
        assert list(tmp_path.iterdir()) == [target]


def _write(target: Path, text: str) -> None:
    for _ in range(5):
        with written_as(target) as temporary:
            temporary.write_text(text)
