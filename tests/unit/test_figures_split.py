"""ForkedDrawers: shares run in forked children give the caller's result, and every failure of a
child (an exception, a crash, a hang) ends with its share run again in the caller."""

import os
import time
from pathlib import Path

import pytest

from granmix.figures import split
from granmix.figures.split import ForkedDrawers, split_processes

PARENT = os.getpid()

needs_fork = pytest.mark.skipif(split_processes() == 0, reason="no fork or one CPU here")


def write(path, text):
    """A share: write ``text`` and the writer's pid to ``path``."""
    Path(path).write_text(f"{text} {os.getpid()}")
    return [Path(path)]


def fail_in_child(path, text):
    if os.getpid() != PARENT:
        raise RuntimeError("only in the child")
    return write(path, text)


def crash_in_child(path, text):
    if os.getpid() != PARENT:
        os._exit(3)  # no answer, the pipe closes
    return write(path, text)


def hang_in_child(path, text):
    if os.getpid() != PARENT:
        time.sleep(60)
    return write(path, text)


def nap():
    """A slow warm-up."""
    time.sleep(2.0)


def fail_everywhere(path, text):
    raise ValueError("bad share")


def writer(path):
    return int(Path(path).read_text().split()[-1])


def test_one_process_runs_everything_here(tmp_path):
    with ForkedDrawers((), processes=1) as drawers:
        assert drawers.size == 0
        got = drawers.run([(write, (tmp_path / f"{k}.txt", k)) for k in range(3)])
    assert got == [[tmp_path / f"{k}.txt"] for k in range(3)]
    assert {writer(p[0]) for p in got} == {PARENT}


@needs_fork
def test_the_child_draws_its_share(tmp_path):
    with ForkedDrawers(["json"], processes=None) as drawers:
        assert drawers.size == split.CHILDREN
        shares = [(write, (tmp_path / f"{k}.txt", k)) for k in range(drawers.size + 1)]
        got = drawers.run(shares)
    assert got == [[tmp_path / f"{k}.txt"] for k in range(len(shares))]
    assert writer(got[0][0]) == PARENT
    assert all(writer(p[0]) != PARENT for p in got[1:])  # drawn elsewhere ...
    assert [Path(p[0]).read_text().split()[0] for p in got] == [str(k) for k in range(len(got))]


@needs_fork
@pytest.mark.parametrize("share", [fail_in_child, crash_in_child])
def test_a_failed_child_share_is_run_here(tmp_path, share):
    with ForkedDrawers((), processes=2) as drawers:
        shares = [(write, (tmp_path / "0.txt", 0))]
        shares += [(share, (tmp_path / f"{k}.txt", k)) for k in range(1, drawers.size + 1)]
        got = drawers.run(shares)
    assert [writer(p[0]) for p in got] == [PARENT] * len(shares)


@needs_fork
def test_a_hung_child_is_stopped_and_its_share_run_here(tmp_path, monkeypatch):
    monkeypatch.setattr(split, "CHILD_TIMEOUT", 1.0)
    start = time.perf_counter()
    with ForkedDrawers((), processes=2) as drawers:
        children = [child for child, _ in drawers._children]
        shares = [(write, (tmp_path / "0.txt", 0))]
        shares += [(hang_in_child, (tmp_path / f"{k}.txt", k)) for k in range(1, drawers.size + 1)]
        got = drawers.run(shares)
    assert time.perf_counter() - start < 20.0
    assert [writer(p[0]) for p in got] == [PARENT] * len(shares)
    assert all(not c.is_alive() and c.exitcode is not None for c in children)


@needs_fork
def test_a_share_that_fails_everywhere_raises_here(tmp_path):
    with ForkedDrawers((), processes=2) as drawers:
        shares = [(write, (tmp_path / "0.txt", 0))]
        shares += [(fail_everywhere, (tmp_path / "1.txt", 1))] * drawers.size
        with pytest.raises(ValueError, match="bad share"):
            drawers.run(shares)


@needs_fork
def test_an_error_here_stops_the_working_children_at_once(tmp_path):
    start = time.perf_counter()
    with pytest.raises(ValueError, match="bad share"), ForkedDrawers((), 2) as drawers:
        children = [child for child, _ in drawers._children]
        shares = [(fail_everywhere, (tmp_path / "0.txt", 0))]
        shares += [(hang_in_child, (tmp_path / "1.txt", 1))] * drawers.size
        drawers.run(shares)
    assert time.perf_counter() - start < 10.0  # not the child's 60 s, nor CHILD_TIMEOUT
    assert all(not c.is_alive() for c in children)


@needs_fork
def test_closing_unused_children_ends_them(tmp_path):
    drawers = ForkedDrawers(["json"], processes=2)
    children = [child for child, _ in drawers._children]
    drawers.close()
    assert drawers.size == 0
    assert all(c.exitcode == 0 for c in children)


@needs_fork
def test_the_shares_must_match_the_children(tmp_path):
    with ForkedDrawers((), processes=2) as drawers, pytest.raises(ValueError, match="shares"):
        drawers.submit([(write, (tmp_path / "0.txt", 0))] * (drawers.size + 2))


def test_split_processes_follows_the_limit():
    assert split_processes(1) == 0
    assert split_processes(None) in (0, split.CHILDREN)
    assert split_processes(2) == split_processes(None)


@pytest.mark.parametrize("bad", [0, -1, 1.5, "2", True, float("nan")])
def test_a_bad_process_count_is_one_clear_error(bad):
    from granmix.params import ParameterError

    with pytest.raises(ParameterError, match="processes"):
        split_processes(bad)


@needs_fork
def test_a_share_named_by_a_string_is_imported_where_it_runs(tmp_path):
    for k in range(3):
        (tmp_path / f"{k}.txt").write_text("x")
    pattern = str(tmp_path / "*.txt")
    # the children warm up by importing a module and calling a function (no arguments)
    with ForkedDrawers(["glob", "gc:collect"], processes=2) as drawers:
        got = drawers.run([("glob:glob", (pattern,))] * (drawers.size + 1))
    assert [sorted(map(str, paths)) for paths in got] == [sorted(
        str(tmp_path / f"{k}.txt") for k in range(3))] * len(got)  # fmt: skip


@needs_fork
def test_a_large_share_does_not_wait_for_a_busy_child(tmp_path):
    """The share is written to the pipe by a thread: submit returns while the child, still
    warming up (here: sleeping 2 s), has not read its 8 MB yet."""
    big = "x" * (8 * 2**20)
    with ForkedDrawers(["time", "tests.unit.test_figures_split:nap"], processes=2) as drawers:
        start = time.perf_counter()
        drawers.submit([(write, (tmp_path / "0.txt", "0"))] + [(write, (tmp_path / "1.txt", big))])
        assert time.perf_counter() - start < 1.0
        got = drawers.collect()
    assert Path(got[1][0]).read_text().startswith("x" * 100)
    assert writer(got[1][0]) != PARENT  # the child read it after its nap and wrote it


def write_freeze_count(path):
    """A share: write how many objects the collector has frozen while it runs."""
    import gc

    Path(path).write_text(str(gc.get_freeze_count()))
    return [Path(path)]


@pytest.mark.parametrize("processes", [1, None])
def test_the_callers_share_runs_with_its_heap_frozen_and_given_back_after(tmp_path, processes):
    import gc

    before = gc.get_freeze_count()
    with ForkedDrawers((), processes=processes) as drawers:
        shares = [(write_freeze_count, (tmp_path / f"{k}.txt",)) for k in range(drawers.size + 1)]
        got = drawers.run(shares)
        assert gc.get_freeze_count() == before
    assert int(Path(got[0][0]).read_text()) > before  # the caller's objects, frozen


_ORPHAN = """
import os, signal, sys, time
from granmix.figures.split import ForkedDrawers
from pathlib import Path

def nap():
    time.sleep(2.0)

drawers = ForkedDrawers(["__main__:nap"], processes=None)
child = drawers._children[0][0]
# a share far larger than the pipe's buffer: its sender blocks until the napping child reads
drawers.submit([(Path, ("a",)), (len, (b"x" * 50_000_000,))])
time.sleep(0.2)
print(child.pid, flush=True)
os.kill(os.getpid(), signal.SIGKILL)  # the caller dies in the middle of sending the share
"""


@needs_fork
def test_a_child_whose_caller_dies_while_sending_its_share_exits():
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-c", _ORPHAN], capture_output=True, text=True,
                          timeout=60)  # fmt: skip
    assert proc.returncode == -9, proc.stderr
    pid = int(proc.stdout.split()[0])
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return
        time.sleep(0.1)
    os.kill(pid, 9)
    pytest.fail("the orphaned child still waits for the rest of its share")
