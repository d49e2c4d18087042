"""What the commands share: the exit codes, the start time, progress and the parsing of option values."""

from __future__ import annotations

import argparse
import contextlib
import sys
import time
from collections.abc import Callable, Iterator

from ..errors import ConfigError

_STARTED = time.perf_counter()  # the command's start, for the total wall time simulate prints

EXIT_OK, EXIT_NEGATIVE, EXIT_INPUT, EXIT_COMPUTE, EXIT_INTERNAL, EXIT_INTERRUPTED = 0, 1, 2, 3, 4, 130


def _vector(text: str) -> list[float]:
    """Parse comma-separated numbers, one per joint (no evaluation of expressions; the command
    checks the count against its model)."""
    parts = [p for p in text.replace(" ", "").split(",") if p]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, found {text!r}") from None
    if not 1 <= len(values) <= 64 or not all(abs(v) < float("inf") for v in values):
        raise argparse.ArgumentTypeError(f"expected 1 to 64 finite comma-separated numbers, found {text!r}")
    return values


def _number_option(value: str | None, key: str, low: float, high: float, *, unit: str,
                   low_open: bool = False) -> float | None:  # fmt: skip
    """A numeric command-line option within [low, high] (None when not given); exit 2 naming it otherwise."""
    from ..config import check_range

    if value is None:
        return None
    try:
        x = float(value)
    except ValueError:
        raise ConfigError(f"expected a number ({unit}), found {value!r}", key=key) from None
    return check_range(x, low, high, file="command line", key=key, low_open=low_open, unit=unit)


def _int_option(text: str, field: str, low: int, high: int) -> int:
    try:
        v = int(text)
    except ValueError:
        raise ConfigError(f"expected an integer in [{low}, {high}], found {text!r}", key=field) from None
    if not low <= v <= high:
        raise ConfigError(f"expected an integer in [{low}, {high}], found {v}", key=field)
    return v


class _Progress:
    """Progress on standard error: a bar redrawn in place on a terminal (it goes when the command ends, so that
    what stays is the result or the one-line error); when standard error is not a terminal (a log file, a pipe,
    CI), one start line and one end line instead, as pip and Dask do, so that a log holds no partial lines."""

    def __init__(self, desc: str, unit: str, total: float, bar_format: str | None = None) -> None:
        self.desc, self.unit, self.total, self.n = desc, unit, total, 0.0
        self._t0 = time.perf_counter()
        self._bar = None
        try:
            tty = sys.stderr.isatty()
        except (AttributeError, ValueError):
            tty = False
        if tty:
            from tqdm import tqdm

            self._bar = tqdm(total=total, unit=unit, desc=desc, file=sys.stderr, leave=False, bar_format=bar_format)
        else:
            print(f"{desc}: started (total {_fmt_total(total)} {unit})", file=sys.stderr, flush=True)

    def update_to(self, n: float, total: float | None = None) -> None:
        """The count reached (and the total, when it changes)."""
        self.n = n
        if total is not None:
            self.total = total
        if self._bar is not None:
            self._bar.total = self.total
            self._bar.n = n
            self._bar.refresh()

    def close(self, ok: bool = True) -> None:
        """Remove the bar, or print the end line (on success: a failure's one line is its error)."""
        if self._bar is not None:
            self._bar.close()
            return
        if ok:
            print(f"{self.desc}: done, {_fmt_total(self.n)} of {_fmt_total(self.total)} {self.unit} in "
                  f"{time.perf_counter() - self._t0:.3g} s", file=sys.stderr, flush=True)  # fmt: skip


def _fmt_total(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else f"{x:g}"


@contextlib.contextmanager
def _counter(desc: str, unit: str, total: int, quiet: bool) -> Iterator[Callable[[int, int], None]]:
    """Progress on standard error counting ``unit``s (:class:`_Progress`), and its callback progress(done, total)."""
    if quiet:
        yield lambda done, total: None
        return
    bar = _Progress(desc, unit, total)
    ok = False
    try:
        yield lambda done, total: bar.update_to(done, total)
        ok = True
    finally:
        bar.close(ok)
