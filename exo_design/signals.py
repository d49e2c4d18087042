"""Interrupts (SIGINT, SIGTERM) as input: a clean stop with exit code 130, never a false failure.

CVODES calls back into Python while it integrates; a KeyboardInterrupt raised there surfaces as
"the right-hand side failed" (CV_RHSFUNC_FAIL), which would be reported as a failed computation
(exit 3). The command line therefore installs :func:`install`: inside a :func:`deferred` block (an
integration window, a fraction of a second) a signal is only recorded, and the block raises
:class:`KeyboardInterrupt` when it ends; elsewhere the signal raises at once. Either way the
writers' cleanup runs (no temporary file is left behind) and the command exits with 130.
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator
from typing import Any

__all__ = ["install", "deferred", "pending", "raise_if_pending", "Interrupted"]

_pending: int | None = None
_depth = 0


class Interrupted(KeyboardInterrupt):
    """A SIGINT or SIGTERM received by the command line (``signum`` says which)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _handler(signum: int, frame: Any) -> None:
    global _pending
    _pending = signum
    if _depth == 0:
        raise Interrupted(signum)


def install() -> None:
    """Route SIGINT and SIGTERM through :func:`_handler` (the command line calls this once)."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        if signal.getsignal(sig) is not signal.SIG_IGN:
            signal.signal(sig, _handler)


def pending() -> int | None:
    """The signal received and not yet acted on, if any."""
    return _pending


def raise_if_pending() -> None:
    """Raise :class:`Interrupted` if a signal was recorded (and forget it: it is acted on once)."""
    global _pending
    if _pending is not None:
        signum, _pending = _pending, None
        raise Interrupted(signum)


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Record signals instead of raising them inside the block; raise when the outermost block ends."""
    global _depth
    _depth += 1
    try:
        yield
    finally:
        _depth -= 1
    if _depth == 0:
        raise_if_pending()
