"""The design error type, apart from the modules that raise it (so none imports another for it)."""

from __future__ import annotations

__all__ = ["DesignError"]


class DesignError(ValueError):
    """A design parameter is invalid; the message names the parameter and its allowed range."""
