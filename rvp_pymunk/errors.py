"""Errors raised for bad input. All are ``ValueError`` subclasses."""

from __future__ import annotations

__all__ = ["InputError", "ParamsError", "RVPError"]


class RVPError(ValueError):
    """Base class of every error this package raises for a user's mistake."""


class InputError(RVPError):
    """A path, grid or point cloud that cannot be used (shape, NaN, empty, ...)."""


class ParamsError(RVPError):
    """A :class:`~rvp_pymunk.Params` field with a value outside its domain."""
