"""The errors of a depth frame from which no cloud (or no depth scale) can be made: :mod:`bayesgrasp_core.perception`
raises and re-exports them, :mod:`bayesgrasp_core.depth_scale` raises them too (one module both import, so that
perception can call the depth-scale correction)."""

from __future__ import annotations

__all__ = ["PerceptionError", "EmptyMaskError", "InsufficientPointsError", "InvalidFrameError"]


class PerceptionError(ValueError):
    """A frame from which no cloud can be made (the message says why)."""


class EmptyMaskError(PerceptionError):
    """The segmentation found no object pixel: an empty workspace."""


class InsufficientPointsError(PerceptionError):
    """Fewer valid object points than the configured minimum."""


class InvalidFrameError(PerceptionError):
    """Depth, K or a pose with the wrong shape or non-finite entries."""
