"""The examples run, and say what they should."""

import subprocess
import sys
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def run(script, *args, cwd):
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / script), *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def test_single_run(tmp_path):
    out = run("single_run.py", str(tmp_path), cwd=tmp_path)
    assert "status steady" in out and "S_inf" in out
    assert (tmp_path / "single_run.nc").exists() and (tmp_path / "single_run.png").exists()


def test_custom_sweep(tmp_path):
    out = run("custom_sweep.py", str(tmp_path / "s"), cwd=tmp_path)
    assert "6 cases: 6 run" in out
    lines = [line for line in out.splitlines() if line[:5].strip().replace(".", "").isdigit()]
    assert len(lines) == 6
    again = run("custom_sweep.py", str(tmp_path / "s"), cwd=tmp_path)
    assert "6 already finished" in again
