"""Paths and arguments that ``write_netcdf`` (and the atomic writer behind every file) refuses
before writing anything: one ParameterError naming the argument, or NotADirectoryError ("... is
not a folder") for a path under a regular file; nothing is left behind."""

import os

import numpy as np
import pytest
import xarray as xr

import granmix as gm
from granmix.io.atomic import atomic_path, write_text_atomic


def _dataset() -> xr.Dataset:
    return xr.Dataset({"x": ("n", np.arange(5.0), {"units": "1", "long_name": "x"})})


def _tree(root):
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


@pytest.fixture
def here(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "out").mkdir()
    (tmp_path / "afile").write_text("keep")
    return tmp_path


BAD_PATHS = [
    ("", "path is empty; give the file to write, such as 'run.nc'"),
    ("a\0b.nc", "contains a NUL byte"),
    ("out/newdir/", "path='out/newdir/' names a folder, not a file; .* 'out/newdir/run.nc'"),
    ("out/newdir/.", "names a folder, not a file"),
    ("out/..", "names a folder, not a file"),
    ("out", "path='out' is an existing folder, not a file; .* 'out/run.nc'"),
    (None, r"must be a file path \(str or os.PathLike\), got NoneType"),
]


@pytest.mark.parametrize("path, match", BAD_PATHS)
def test_write_netcdf_refuses_a_path_that_cannot_name_a_file(here, path, match):
    before = _tree(here)
    with pytest.raises(gm.ParameterError, match=match):
        gm.write_netcdf(_dataset(), path)
    assert _tree(here) == before  # no file, no folder, no temporary file


@pytest.mark.parametrize("path, match", BAD_PATHS[:-1])
def test_every_atomic_writer_refuses_them_too(here, path, match):
    before = _tree(here)
    with pytest.raises(gm.ParameterError, match=match.replace("run.nc", "file.txt")):
        write_text_atomic(path, "text")
    with pytest.raises(gm.ParameterError), atomic_path(path):
        pass  # pragma: no cover - refused on entry
    assert _tree(here) == before


@pytest.mark.parametrize("under", ["afile/x.nc", "afile/a/b/x.nc"])
def test_a_path_under_a_regular_file_is_not_a_folder(here, under):
    with pytest.raises(NotADirectoryError) as info:
        gm.write_netcdf(_dataset(), under)
    assert isinstance(info.value, OSError)  # the CLI's "granmix: error: ..." (exit 1)
    assert f"cannot write {under!r}: 'afile' is not a folder" in str(info.value)
    assert (here / "afile").read_text() == "keep"
    assert _tree(here) == ["afile", "out"]


def test_a_run_object_is_refused_with_the_way_to_its_dataset(here):
    run = gm.simulate(gm.Parameters(size_ratio=1), ic="mixed", nz=50)
    with pytest.raises(gm.ParameterError, match=r"got Run; for a run use run.to_dataset\(\)"):
        gm.write_netcdf(run, "r.nc")
    with pytest.raises(gm.ParameterError, match="must be an xarray.Dataset, got dict$"):
        gm.write_netcdf({"x": 1}, "r.nc")
    assert not (here / "r.nc").exists()


@pytest.mark.parametrize("path", ["new/deeper/r.nc", b"r.nc", "out/r.nc"])
def test_file_paths_are_written_and_their_folders_made(here, path):
    written = gm.write_netcdf(_dataset(), path)
    assert written == here.joinpath(os.fsdecode(path)).relative_to(here)
    np.testing.assert_array_equal(gm.open_dataset(written)["x"].values, np.arange(5.0))
