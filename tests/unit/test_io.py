"""The atomic writer behind every file: same-folder temporary file, os.replace, the umask, and
no temporary file left behind on failure."""

import json
import os
import stat

import numpy as np
import pytest
import xarray as xr

from granmix.io import atomic
from granmix.io.atomic import atomic_path, write_json_atomic, write_text_atomic
from granmix.io.netcdf import open_dataset, write_netcdf
from granmix.study.jobs import _write_csv


def _dataset() -> xr.Dataset:
    return xr.Dataset({"x": ("n", np.arange(5.0), {"units": "1", "long_name": "x"})})


WRITERS = {
    "nc": lambda p: write_netcdf(_dataset(), p),
    "json": lambda p: write_json_atomic(p, {"a": 1}),
    "md": lambda p: write_text_atomic(p, "# report\n"),
    "csv": lambda p: _write_csv(p, [{"a": 1.5, "b": "x"}]),
}


@pytest.fixture
def umask():
    old = os.umask(0o022)
    os.umask(old)

    def set_mask(mask: int) -> None:
        os.umask(mask)

    yield set_mask
    os.umask(old)


@pytest.mark.parametrize("kind", sorted(WRITERS))
@pytest.mark.parametrize("mask", [0o022, 0o077, 0o002])
def test_files_follow_the_umask_like_open(kind, mask, umask, tmp_path):
    umask(mask)
    path = tmp_path / f"out.{kind}"
    WRITERS[kind](path)
    plain = tmp_path / "plain.txt"
    plain.write_text("x")  # what a normal open() gives under the same umask
    mode = stat.S_IMODE(path.stat().st_mode)
    assert mode == 0o666 & ~mask == stat.S_IMODE(plain.stat().st_mode)
    assert [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")] == []


def test_written_contents_round_trip(tmp_path):
    write_json_atomic(tmp_path / "a.json", {"case": {"x": 1.0}, "message": "m"})
    assert json.loads((tmp_path / "a.json").read_text()) == {"case": {"x": 1.0}, "message": "m"}
    write_text_atomic(tmp_path / "sub" / "r.md", "text")  # the folder is created
    assert (tmp_path / "sub" / "r.md").read_text() == "text"
    ds = open_dataset(write_netcdf(_dataset(), tmp_path / "d.nc"))
    np.testing.assert_array_equal(ds["x"].values, np.arange(5.0))


def test_the_temporary_file_is_in_the_same_folder_and_replaced(tmp_path, monkeypatch):
    seen = []
    real = os.replace

    def spy(src, dst):
        seen.append((os.fspath(src), os.fspath(dst)))
        real(src, dst)

    monkeypatch.setattr(atomic.os, "replace", spy)
    write_text_atomic(tmp_path / "r.md", "new")
    ((src, dst),) = seen
    assert os.path.dirname(src) == os.path.dirname(dst) == str(tmp_path)
    assert os.path.basename(src).startswith(".r.md.") and src.endswith(".tmp")


@pytest.mark.parametrize("kind", sorted(WRITERS))
def test_a_failure_leaves_the_old_file_and_no_temporary(kind, tmp_path, monkeypatch):
    path = tmp_path / f"out.{kind}"
    path.write_text("old")

    def boom(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(atomic.os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        WRITERS[kind](path)
    assert path.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]


def test_a_failure_while_writing_removes_the_temporary(tmp_path):
    with pytest.raises(RuntimeError), atomic_path(tmp_path / "x.md") as tmp:
        tmp.write_text("half")
        raise RuntimeError("interrupted")
    assert list(tmp_path.iterdir()) == []
    bad = _dataset().assign_attrs(nested={"a": 1})  # netCDF cannot store a dict attribute
    with pytest.raises(TypeError):
        write_netcdf(bad, tmp_path / "bad.nc")
    assert list(tmp_path.iterdir()) == []
