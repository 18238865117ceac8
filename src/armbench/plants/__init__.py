"""The arm and its linear models."""

from .linearize import LinearModel, discretize, jacobian, paper_model
from .two_link import TwoLinkArm, TwoLinkParams

__all__ = ["LinearModel", "TwoLinkArm", "TwoLinkParams", "discretize", "jacobian", "paper_model"]
