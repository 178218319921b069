"""SIGINT and SIGTERM stop every command: deliverable whatever the parent left behind.

A process inherits its parent's signal mask and its ignored signals: a Ray worker blocks
SIGINT, a non-interactive shell starts ``cmd &`` with SIGINT ignored, and a test runner can
leave either behind. Python then never raises KeyboardInterrupt, and ``kill -INT`` (the stop
the commands document) does nothing: the command runs to its end or forever. Every entry
point calls :func:`make_stop_signals_deliverable` first.

Interface: :func:`make_stop_signals_deliverable` ``() -> None``.
"""

from __future__ import annotations

import signal
import threading

STOP_SIGNALS = frozenset({signal.SIGINT, signal.SIGTERM})


def make_stop_signals_deliverable() -> None:
    """Unblock SIGINT and SIGTERM in this thread and, in the main thread, undo an inherited SIG_IGN of either.

    An ignored SIGINT gets Python's own handler (KeyboardInterrupt), an ignored SIGTERM the
    default action; handlers the program installed are left as they are.
    """
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
    if threading.current_thread() is not threading.main_thread():
        return  # only the main thread may set handlers
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if signal.getsignal(signal.SIGTERM) is signal.SIG_IGN:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
