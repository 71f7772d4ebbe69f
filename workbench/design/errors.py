"""The design error type, apart from the modules that raise it (so none imports another for it)."""

from __future__ import annotations

__all__ = ["DesignError", "check_path", "check_type"]


class DesignError(ValueError):
    """A design parameter is invalid; the message names the parameter and its allowed range."""


def check_type(name: str, value, expected, what: str) -> None:
    """TypeError naming the parameter unless ``value`` is an ``expected`` instance; ``what``
    says what it accepts and how to make one ("a Column, from generate_column(design)"). The
    public entry points call it first, so a wrong argument is named where it is given, not
    found later as an attribute missing deep inside."""
    if not isinstance(value, expected):
        shown = repr(value)
        shown = shown if len(shown) <= 60 else shown[:57] + "..."
        raise TypeError(f"{name} must be {what}, got {type(value).__name__} {shown}")


def check_path(name: str, value, what: str) -> None:
    """TypeError naming the parameter unless ``value`` is a path (text or ``os.PathLike``);
    ``what`` says which ("the path of a pose CSV")."""
    import os

    check_type(name, value, (str, os.PathLike), what)
