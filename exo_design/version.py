"""The package version, in a leaf module that every layer may import (nothing imports upward)."""

__version__ = "0.2.0"
