"""The error perception raises when an image holds no brick it can measure."""

from __future__ import annotations

__all__ = ["PerceptionError"]


class PerceptionError(ValueError):
    """The input is well-formed but no trustworthy brick pose can be estimated from it.

    Raised instead of returning a pose when there is nothing in view, too few points, no plane
    with enough support, or a top face whose measured size does not match the brick. A subclass
    of ``ValueError`` so that callers catching bad input catch this too.
    """
