"""Where exo_design keeps what it compiles: one directory, chosen once, light to import."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["cache_dir"]


def cache_dir() -> Path:
    """The root of the on-disk cache (created on first write).

    ``$EXO_DESIGN_CACHE`` if set, else ``$XDG_CACHE_HOME/exo_design``, else ``~/.cache/exo_design``.
    Everything in it can be deleted at any time; it is rebuilt on demand.
    """
    env = os.environ.get("EXO_DESIGN_CACHE")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "exo_design"
