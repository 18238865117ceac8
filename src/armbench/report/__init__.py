"""Reports: tables, figures and the self-contained study report.

The writers load on first use (PEP 562), so that the tables (:mod:`.tables`) can be
imported without matplotlib, which the figures need (about 0.35 s to import)."""

__all__ = ["metrics_document", "write_comparison", "write_paper_outputs"]

_WHERE = {"write_comparison": ".compare", "metrics_document": ".write",
          "write_paper_outputs": ".write"}


def __getattr__(name: str):
    if name in _WHERE:
        from importlib import import_module

        return getattr(import_module(_WHERE[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
