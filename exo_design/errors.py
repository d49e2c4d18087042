"""The exception hierarchy of exo_design.

Every error the package raises on purpose derives from :class:`ExoDesignError`; the command line
turns each into one line on standard error and the exit code given by its ``exit_code``
attribute (documented in docs/guide/command-line.md):

* 0: success (a certificate, when one is asked for, holds);
* 1: the command ran and its verdict is negative (reserved for certification and verification);
* 2: invalid input (:class:`ConfigError`, :class:`UnknownFormError`, ...);
* 3: a computation failed (:class:`ModelError`, :class:`TranslationError`, :class:`SimulationError`).
"""

from __future__ import annotations

__all__ = [
    "ExoDesignError",
    "ConfigError",
    "UnknownFormError",
    "NotHurwitzError",
    "OutputError",
    "ModelError",
    "ComputationError",
    "TranslationError",
    "SimulationError",
]


class ExoDesignError(Exception):
    """Base class of every error raised by exo_design."""

    exit_code: int = 3


class ConfigError(ExoDesignError, ValueError):
    """Invalid input: a file, a field or an argument that does not hold what is expected.

    Parameters
    ----------
    message : str
        What was expected and what was found.
    file : str, optional
        The file the value came from, if any.
    key : str, optional
        The dotted key or field name of the offending value.
    """

    exit_code = 2

    def __init__(self, message: str, *, file: str | None = None, key: str | None = None) -> None:
        self.file = file
        self.key = key
        self.detail = message
        parts = []
        if file is not None:
            parts.append(f"{file}")
        if key is not None:
            parts.append(f"{key}")
        prefix = ": ".join(parts)
        super().__init__(f"{prefix}: {message}" if prefix else message)

    def __reduce__(self) -> tuple:
        """Rebuilt with its file and key (an error raised on a Dask worker reaches the command as itself)."""
        return (_rebuild_config_error, (type(self), self.detail, self.file, self.key))


def _rebuild_config_error(cls: type, message: str, file: str | None, key: str | None) -> ConfigError:
    return cls(message, file=file, key=key)


class UnknownFormError(ConfigError):
    """A model form that does not exist; the message lists the valid ones."""


class NotHurwitzError(ConfigError):
    """Gains for which A_K = A + BK or A_L = A + LC is not Hurwitz; the message names the eigenvalues."""


class OutputError(ConfigError):
    """An output path that cannot be written (a folder, a file as its parent, a read-only place).

    Exit code 2, like every bad input: the user named the path.
    """


class ComputationError(ExoDesignError):
    """A computation whose result cannot be trusted: an overflow, a NaN, a solver that did not
    converge, a recomputation that disagrees. Exit code 3; never turned into a verdict."""


class ModelError(ExoDesignError):
    """A model cannot do what was asked (for example, an energy for a form without potential)."""


class TranslationError(ExoDesignError):
    """A sympy expression holds a construct the sympy-to-casadi translator does not support."""


class SimulationError(ExoDesignError):
    """An integration that failed or blew up; carries the time (s) and the state there.

    Attributes
    ----------
    time : float
    state : tuple of float
        The closed-loop state z = (q, qd, x1_hat, x2_hat, theta, T) at (or just before) ``time``.
    """

    def __init__(self, message: str, *, time: float, state: object) -> None:
        self.time = float(time)
        self.state = tuple(float(x) for x in state)  # type: ignore[attr-defined]
        self.detail = message
        q = ", ".join(f"{x:.4g}" for x in self.state[:5])
        super().__init__(f"{message} (t = {self.time:.6g} s, q = [{q}] rad)")

    def __reduce__(self) -> tuple:
        """Rebuilt with its time and state (across a Dask worker's boundary)."""
        return (_rebuild_simulation_error, (type(self), self.detail, self.time, self.state))


def _rebuild_simulation_error(cls: type, message: str, time: float, state: tuple) -> SimulationError:
    return cls(message, time=time, state=state)
