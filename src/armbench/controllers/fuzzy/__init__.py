"""Mamdani fuzzy inference (vectorised, compiled) and the paper's gain scheduler."""

from .controller import FuzzyGainScheduler
from .fis import FisFormatError, dumps_fis, loads_fis, read_fis, write_fis
from .mamdani import FIS, MF, Rule, Variable
from .paper import DEFAULT_DESIGN, TABLE_I, TABLE_II, FuzzyDesign, even_triangles, paper_systems

__all__ = ["DEFAULT_DESIGN", "FIS", "MF", "TABLE_I", "TABLE_II", "FisFormatError", "FuzzyDesign",
           "FuzzyGainScheduler", "Rule", "Variable", "dumps_fis", "even_triangles", "loads_fis",
           "paper_systems", "read_fis", "write_fis"]
