"""SIGTERM: deferred inside file operations, raised as Terminated outside them."""

from __future__ import annotations

import os
import signal

import pytest

from granmix._signals import Terminated, deferred_termination, handle_sigterm


@pytest.fixture
def sigterm_handled():
    restore = handle_sigterm()
    yield
    restore()


def test_sigterm_raises_terminated(sigterm_handled):
    with pytest.raises(Terminated):
        os.kill(os.getpid(), signal.SIGTERM)
        sum(range(1000))  # the handler runs between these bytecodes


def test_sigterm_inside_a_file_operation_waits_for_its_end(sigterm_handled):
    done = []
    with pytest.raises(Terminated):
        with deferred_termination():
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(1000):  # handlers run between bytecodes: give it many
                pass
            done.append("finished")  # reached: the signal was held
    assert done == ["finished"]


def test_nested_regions_raise_once_at_the_outermost_end(sigterm_handled):
    order = []
    with pytest.raises(Terminated):
        with deferred_termination():
            with deferred_termination():
                os.kill(os.getpid(), signal.SIGTERM)
                sum(range(1000))
            order.append("inner done")
    assert order == ["inner done"]


def test_restore_puts_back_the_previous_handler():
    before = signal.getsignal(signal.SIGTERM)
    restore = handle_sigterm()
    assert signal.getsignal(signal.SIGTERM) is not before
    restore()
    assert signal.getsignal(signal.SIGTERM) is before
