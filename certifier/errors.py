"""Exception types of the certifier. All derive from ``ValueError`` or ``RuntimeError`` so that
callers can catch them generically, and each message names the problem."""

from __future__ import annotations


class ShapeError(ValueError):
    """An invalid polygon or shape description (self-intersection, zero area, not convex, ...)."""


class FormatError(ValueError):
    """A malformed, tampered or version-mismatched file (shape JSON, cage JSON, certificate)."""


class InfeasibleError(RuntimeError):
    """A request that cannot be satisfied under the given constraints (not cageable / certifiable)."""
