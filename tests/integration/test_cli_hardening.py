"""Hostile input at the command line: one line on stderr, exit 2, nothing written."""

from __future__ import annotations

import os
import signal

import pytest

from granmix.cli import main

BINARY = b"\x89PNG\r\n\x1a\n\x00\x00\xff\xfe\x00"


@pytest.mark.parametrize("command", ["run", "sweep"])
def test_binary_config_file_is_one_line(command, tmp_path, capsys):
    cfg = tmp_path / "image.toml"
    cfg.write_bytes(BINARY)
    out = tmp_path / ("never.nc" if command == "run" else "never")
    with pytest.raises(SystemExit) as exc:
        main([command, "--config", str(cfg), "--out", str(out)])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a text" in err[0], err
    assert not out.exists()


def _run_fails(args, capsys, expect):
    with pytest.raises(SystemExit) as exc:
        main(["run", "--size-ratio", "1.5", *args])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and expect in err[0], err


def test_out_under_a_regular_file_refused_before_computing(tmp_path, capsys):
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    _run_fails(["--out", str(blocker / "run.nc")], capsys, "is not a folder")


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux /proc")
def test_out_into_proc_refused(capsys):
    _run_fails(["--out", "/proc/granmix-run.nc"], capsys, "cannot write the run file")


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes to a mode-0555 folder")
def test_out_into_read_only_folder_refused(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        _run_fails(["--out", str(ro / "run.nc")], capsys, "cannot write the run file")
    finally:
        ro.chmod(0o755)


def test_plot_with_unknown_suffix_refused_and_nothing_written(tmp_path, capsys):
    out = tmp_path / "run.nc"
    _run_fails(["--out", str(out), "--plot", str(tmp_path / "fig.xyz")], capsys, "suffix '.xyz'")
    assert not out.exists()


def test_plot_into_proc_refused_and_nothing_written(tmp_path, capsys):
    out = tmp_path / "run.nc"
    if not os.path.isdir("/proc/self"):
        pytest.skip("needs Linux /proc")
    _run_fails(["--out", str(out), "--plot", "/proc/fig.png"], capsys, "cannot write the figure")
    assert not out.exists()


def test_out_and_plot_the_same_file_refused(tmp_path, capsys):
    same = tmp_path / "x.png"
    _run_fails(["--out", str(same), "--plot", str(same)], capsys, "the same file")
    assert not same.exists()


@pytest.mark.parametrize("command", ["reproduce", "sweep"])
def test_results_folder_that_cannot_be_written_refused(command, tmp_path, capsys):
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    args = [command, "--out", str(blocker / "results")]
    if command == "sweep":
        cfg = tmp_path / "s.toml"
        cfg.write_text("[sweep.grid]\nsize_ratio = [1.5]\n")
        args += ["--config", str(cfg)]
    with pytest.raises(SystemExit) as exc:
        main(args)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is not a folder" in err[0], err
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["afile"] + (["s.toml"] if command == "sweep" else [])
    )


def test_sigterm_stops_reproduce_cleanly(tmp_path):
    # a SIGTERM mid-study: one line, exit 143, no temporary file left, and it really stops
    import subprocess
    import sys
    import time

    out = tmp_path / "res"
    cmd = [sys.executable, "-m", "granmix.cli", "reproduce", "--out", str(out)]
    proc = subprocess.Popen(
        [*cmd, "--workers", "1", "--no-figures", "--quiet"],
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list((out / "runs").glob("*.nc"))) < 5:
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    try:
        _, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        pytest.fail("granmix reproduce did not stop within 60 s of SIGTERM")
    assert proc.returncode == 143
    assert err.strip().splitlines()[-1] == "granmix: terminated"
    assert not list(out.rglob(".*.tmp"))
