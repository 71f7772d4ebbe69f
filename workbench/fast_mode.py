"""The fast mode: short runs when the test suite executes the notebooks.

``WORKBENCH_FAST=1`` (set by the test suite, never by the notebooks themselves) makes the notebook
helpers and views build one-layer columns and tiny studies, so that the notebooks carry no test
plumbing. A module of its own, below every room that reads it.
"""

from __future__ import annotations

import os

__all__ = ["fast_mode"]


def fast_mode() -> bool:
    """True when the notebook helpers build short runs (``WORKBENCH_FAST=1``)."""
    return os.environ.get("WORKBENCH_FAST", "") == "1"
