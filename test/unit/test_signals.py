"""
``quatlos_ros.ros.signals.StopSignals``: stop signals recorded, never raised.

Signals are sent to this very process (handled in the main thread, where pytest runs the
test); the handlers the test found are always put back.
"""

import os
import signal
import time

import pytest
from quatlos_ros.ros import signals


@pytest.fixture
def saved_handlers():
    saved = {s: signal.getsignal(s) for s in signals.STOP_SIGNALS}
    yield
    for signum, handler in saved.items():
        signal.signal(signum, handler)


def _deliver(signum):
    os.kill(os.getpid(), signum)
    time.sleep(0.01)     # the handler runs at the next bytecode boundary of this thread


@pytest.mark.parametrize('signum', signals.STOP_SIGNALS)
def test_a_stop_signal_is_recorded_and_raises_nothing(saved_handlers, signum):
    stop = signals.StopSignals()
    assert not stop.requested
    _deliver(signum)
    _deliver(signal.SIGINT)       # a second one (Ctrl-C plus ros2 launch's own)
    assert stop.requested and stop.received == signum


def test_after_a_signal_release_ignores_later_ones_at_the_os_level(saved_handlers):
    stop = signals.StopSignals()
    _deliver(signal.SIGTERM)
    stop.release()
    for signum in signals.STOP_SIGNALS:
        # SIG_IGN, which Python's finalisation leaves in place (a Python handler would be
        # reset to the default action, and a late signal would kill the process).
        assert signal.getsignal(signum) is signal.SIG_IGN
    _deliver(signal.SIGINT)


def test_without_a_signal_release_restores_the_previous_handlers(saved_handlers):
    def previous(signum, frame):
        pass
    for signum in signals.STOP_SIGNALS:
        signal.signal(signum, previous)
    stop = signals.StopSignals()
    stop.release()
    for signum in signals.STOP_SIGNALS:
        assert signal.getsignal(signum) is previous


def test_a_handler_python_did_not_install_is_restored_as_the_default(saved_handlers,
                                                                     monkeypatch):
    # signal.signal returns None for a previous handler installed outside Python (C code).
    real_signal = signal.signal
    previous = {}

    def install(signum, handler):
        previous[signum] = real_signal(signum, handler)
        return None if handler is not signal.SIG_DFL else previous[signum]
    monkeypatch.setattr(signals.signal, 'signal', install)
    stop = signals.StopSignals()
    stop.release()
    monkeypatch.undo()
    for signum in signals.STOP_SIGNALS:
        assert signal.getsignal(signum) is signal.SIG_DFL
