"""Signals as stop requests: noted, never raised in the middle of work."""

import signal

import pytest

from quav_runtime.interrupts import caused_by_interrupt, signals_deferred, StopRequests


def test_signal_inside_deferred_block_comes_after_it():
    done = []
    with pytest.raises(KeyboardInterrupt):
        with signals_deferred():
            signal.raise_signal(signal.SIGINT)
            done.append('rest of the block')
    assert done == ['rest of the block']
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_stop_requests_note_signals_and_give_handlers_back():
    before = signal.getsignal(signal.SIGTERM)
    requests = StopRequests()
    requests.install()
    try:
        requests.install()                  # twice: still gives the original back
        assert not requests and requests.exit_code == 0
        signal.raise_signal(signal.SIGTERM)
        with signals_deferred():            # nested: delivered to the note at the end
            signal.raise_signal(signal.SIGINT)
            assert requests.received == [signal.SIGTERM]
        assert requests.received == [signal.SIGTERM, signal.SIGINT]
        assert requests.exit_code == 143
    finally:
        requests.restore()
    assert signal.getsignal(signal.SIGTERM) is before
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_interrupt_is_found_in_the_exception_chain():
    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise ImportError('initialization failed') from exc      # as rclpy's loader
    except ImportError as wrapped:
        assert caused_by_interrupt(wrapped)
    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt:
            raise ImportError('while handling it')                   # implicit context
    except ImportError as wrapped:
        assert caused_by_interrupt(wrapped)
    assert caused_by_interrupt(KeyboardInterrupt())
    assert not caused_by_interrupt(ImportError('no such module'))
