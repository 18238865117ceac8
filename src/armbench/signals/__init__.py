"""Reference trajectories and disturbances (two channels, one per joint)."""

from .base import Signal
from .library import (
    band_limited_noise,
    constant,
    impulse,
    paper_disturbance,
    paper_reference,
    quintic,
    sinusoid,
    step,
    zero,
)

__all__ = [
    "Signal",
    "band_limited_noise",
    "constant",
    "impulse",
    "paper_disturbance",
    "paper_reference",
    "quintic",
    "sinusoid",
    "step",
    "zero",
]
