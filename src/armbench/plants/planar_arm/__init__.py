"""The n-link planar arm: :class:`PlanarArm` and its compiled kernels (:mod:`.kernel`)."""

from .plant import PlanarArm

__all__ = ["PlanarArm"]
