"""Ctrl-C and SIGTERM turned into a request to stop, never an exception in the middle of work.

A node process must finish what it writes (a bag's last chunk and metadata, a trace, the
process statistics) however a signal falls. Python raises ``KeyboardInterrupt`` at whatever
bytecode runs when the signal is handled, which can be inside a clean-up that then never
completes (rclpy's own handler adds a second path: it shuts the context down, the spin returns,
and the pending ``KeyboardInterrupt`` fires later, in the clean-up; ``run_nodes`` does not
install it). Here a signal only notes itself; the code that owns the loop looks at the note and
stops in order.

Python runs signal handlers in the main thread only, and a handler replaced with
``signal.signal`` takes every signal that has arrived but not yet been handled: swapping the
handler is enough (a thread's signal mask would not be: the kernel hands a process-directed
signal to any thread that does not block it).
"""

from contextlib import contextmanager
import signal

HANDLED = (signal.SIGINT, signal.SIGTERM)
EXIT_CODE = {signal.SIGINT: 130, signal.SIGTERM: 143}


class StopRequests:
    """While installed, SIGINT and SIGTERM are noted in ``received`` instead of raising."""

    def __init__(self):
        self.received: list[int] = []
        self._previous: dict[int, object] = {}

    def _note(self, signum, _frame) -> None:
        self.received.append(signum)

    def install(self) -> None:
        """Take over the handlers (again, harmlessly, if already installed)."""
        for signum in HANDLED:
            previous = signal.signal(signum, self._note)
            self._previous.setdefault(signum, previous)

    def restore(self) -> None:
        """Give the handlers back as they were before ``install``."""
        for signum, previous in self._previous.items():
            if previous is not None:        # None: not a Python handler, nothing to give back
                signal.signal(signum, previous)
        self._previous.clear()

    def __bool__(self) -> bool:
        return bool(self.received)

    @property
    def exit_code(self) -> int:
        """130 for SIGINT, 143 for SIGTERM (the first one received); 0 if none."""
        return EXIT_CODE[self.received[0]] if self.received else 0


def caused_by_interrupt(exc: BaseException | None) -> bool:
    """True when ``exc`` is a KeyboardInterrupt or was raised from or while handling one (an
    import wraps it: rclpy's C library raises ImportError from a Ctrl-C during its load)."""
    while exc is not None:
        if isinstance(exc, KeyboardInterrupt):
            return True
        exc = exc.__cause__ or exc.__context__
    return False


@contextmanager
def signals_deferred():
    """Hold SIGINT and SIGTERM back for the duration; one that came is delivered at the end,
    to whatever handler was in place before (so inside ``StopRequests`` it is only noted)."""
    requests = StopRequests()
    requests.install()
    try:
        yield
    finally:
        requests.restore()
        if requests.received:
            signal.raise_signal(requests.received[0])
