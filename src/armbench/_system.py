"""What the machine offers this process."""

from __future__ import annotations

import gc
import os
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["cores", "end_with_parent", "forking"]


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


def _watch(parent: int, every: float) -> None:
    while os.getppid() == parent:
        time.sleep(every)
    os._exit(1)


def end_with_parent(every: float = 0.5) -> None:
    """In a worker process: end it (at once, ``os._exit``) once the process that started it
    is gone, checked every ``every`` seconds by a daemon thread.  A worker waiting on its
    pool's queue would otherwise wait for ever after its parent was killed (SIGKILL, or
    the machine's out-of-memory killer), since it holds the queue's other end itself."""
    threading.Thread(target=_watch, args=(os.getppid(), every), daemon=True,
                     name="armbench-parent-watch").start()
