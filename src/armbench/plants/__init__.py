"""Plants: the protocol, the paper's two-link arm, the n-link planar arm, linear models."""

from .base import AuxHint, Plant, PlantKernel, check_plant, joint_names
from .linearize import LinearModel, discretize, jacobian, paper_model
from .planar_arm import PlanarArm
from .two_link import TwoLinkArm, TwoLinkParams

__all__ = ["AuxHint", "LinearModel", "PlanarArm", "Plant", "PlantKernel", "TwoLinkArm", "TwoLinkParams",
           "check_plant", "discretize", "jacobian", "joint_names", "paper_model"]
