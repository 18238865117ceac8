"""What the machine offers this process."""

from __future__ import annotations

import gc
import os
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["cores", "forking"]


def cores() -> int:
    """Cores this process may run on."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return os.cpu_count() or 1


@contextmanager
def forking() -> Iterator[None]:
    """Around the start of forked workers: the objects this process holds are moved out of
    the garbage collector's reach (``gc.freeze``) while the workers fork, so that a
    worker's full collection walks only what the worker made, not everything it
    inherited (about 0.1 s a figure worker in the paper study), and leaves the inherited
    pages unwritten.  This process's objects are given back to the collector after
    (unless some were frozen before: then the caller's freeze is left as it was)."""
    mine = gc.get_freeze_count() == 0
    gc.freeze()
    try:
        yield
    finally:
        if mine:
            gc.unfreeze()
