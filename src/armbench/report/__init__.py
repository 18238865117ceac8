"""Reports: tables, figures and the self-contained study report."""

from .compare import write_comparison
from .write import metrics_document, write_paper_outputs

__all__ = ["metrics_document", "write_comparison", "write_paper_outputs"]
