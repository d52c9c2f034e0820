"""The CLI freezes the garbage collector just before its process exits (so the interpreter's
last collection does not walk the whole heap), and only then: a caller that passes argv keeps
its collector as it was."""

import gc
import subprocess
import sys

import pytest

from granmix.cli import main

PROBE = """
import atexit, gc, sys
atexit.register(lambda: print("frozen at exit:", gc.get_freeze_count() > 0, flush=True))
sys.argv = ["granmix", "--version"]
from granmix.cli import main
main()
"""


def test_the_command_line_freezes_before_exit_and_atexit_handlers_still_run():
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True,
                         timeout=120)  # fmt: skip
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[-1] == "frozen at exit: True"
    assert "granmix" in lines[0]  # the version line, written before


def test_a_caller_with_argv_keeps_its_collector():
    before = gc.get_freeze_count()
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert gc.get_freeze_count() == before
