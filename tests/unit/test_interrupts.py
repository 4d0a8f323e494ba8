"""runtime.Interrupts: a tool's SIGINT / SIGTERM noted by the handler and raised at the tool's
own check, never inside a call (where rclpy's pybind11 bindings mangle a KeyboardInterrupt)."""

import os
import signal

import pytest
from rclpy.executors import ExternalShutdownException

from cop_balance_msgs_py.runtime import Interrupts


def test_a_signal_is_raised_at_the_check_not_where_it_lands():
    before = signal.getsignal(signal.SIGINT)
    with pytest.raises(KeyboardInterrupt):
        with Interrupts() as interrupts:
            os.kill(os.getpid(), signal.SIGINT)   # the handler runs here: it only notes it
            reached = True
            interrupts.check()
            reached_after_check = True
    assert reached and 'reached_after_check' not in locals()
    assert signal.getsignal(signal.SIGINT) is before          # the tool's handlers restored


def test_sigterm_is_rclpys_external_shutdown_and_a_late_signal_is_raised_on_exit():
    with pytest.raises(ExternalShutdownException):
        with Interrupts():
            os.kill(os.getpid(), signal.SIGTERM)
    with Interrupts() as interrupts:              # nothing received: nothing raised
        interrupts.check()
    assert interrupts.received == []
