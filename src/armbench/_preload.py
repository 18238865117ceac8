"""A module loaded in a process forked early, its functions called there later.

``armbench paper`` spends its first second on one core: starting numba and loading the
kernels, which the run workers it forks then inherit.  The report's writers load
matplotlib (about 0.4 s of CPU), and so do the figure workers forked from the process
that writes the report.  :class:`Preloaded` forks a process at the start that imports
the writers (and runs ``warm``, e.g. loading the kernels the figures evaluate) on the
other core while this one starts, and waits; :meth:`Preloaded.call` then sends it the
arguments (pickled), runs the function there and returns its result here, or raises
here what it raised there.  Where processes cannot fork, the module is imported here,
at the first call.
"""

from __future__ import annotations

import importlib
import multiprocessing as mp
import os
import pickle
import signal
import threading
import traceback
from collections.abc import Callable
from typing import Any

__all__ = ["Preloaded"]


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def _serve(conn, mine, module: str, warm: Callable[[], None] | None) -> None:
    """The forked process: import, warm, then answer calls until told to stop.  It is
    born ignoring Ctrl-C (SIGINT), which only interrupts a call (the caller stops it
    otherwise); SIGTERM ends it, and during a call interrupts it as Ctrl-C does (what
    the call was writing is cleaned up)."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    mine.close()           # the caller's end: its end of file is then the caller's exit
    parent = os.getppid()
    failed: BaseException | None = None
    try:
        mod = importlib.import_module(module)
        if warm is not None:
            warm()
    except BaseException as exc:       # noqa: BLE001 -- raised in the caller instead
        failed = exc
    while True:
        try:
            while not conn.poll(0.5):   # the caller may be gone with its end held elsewhere
                if os.getppid() != parent:
                    return
            req = conn.recv()
        except (EOFError, OSError):     # the caller is gone
            return
        if req is None:
            return
        name, args, kw = req
        try:
            signal.signal(signal.SIGINT, signal.default_int_handler)
            signal.signal(signal.SIGTERM, _interrupt)      # as armbench's commands do
            try:
                if failed is not None:
                    raise failed
                answer = ("ok", getattr(mod, name)(*args, **kw))
            finally:
                signal.signal(signal.SIGINT, signal.SIG_IGN)
                signal.signal(signal.SIGTERM, signal.SIG_DFL)
        except KeyboardInterrupt:       # what it wrote it has cleaned up, as the caller would
            return
        except BaseException as exc:   # noqa: BLE001 -- raised in the caller
            exc.add_note("(in the report's process)\n" + "".join(traceback.format_exc()))
            answer = ("raised", exc)
        try:
            conn.send(answer)
        except OSError:                 # the caller is gone
            return
        except Exception as exc:       # noqa: BLE001 -- an answer that does not pickle
            conn.send(("raised", RuntimeError(f"{name}: {answer[1]!r} ({exc})")))


class Preloaded:
    """``module`` imported (then ``warm()`` run) in a process forked now; see the module
    docstring.  Use it as a context manager, or :meth:`close` it: the process ends."""

    def __init__(self, module: str, warm: Callable[[], None] | None = None) -> None:
        self.module = module
        self.warm = warm
        self._proc = self._conn = None
        self._busy = False
        if "fork" in mp.get_all_start_methods():
            ctx = mp.get_context("fork")
            self._conn, theirs = ctx.Pipe()
            # not a daemon: it forks workers of its own (the figures')
            self._proc = ctx.Process(target=_serve, args=(theirs, self._conn, module, warm),
                                     name="armbench-report")
            main = threading.current_thread() is threading.main_thread()
            before = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
            try:
                self._proc.start()          # born ignoring Ctrl-C (see _serve)
            finally:
                if main:
                    signal.signal(signal.SIGINT, before)
            theirs.close()

    def call(self, name: str, *args: Any, **kw: Any) -> Any:
        """``module.name(*args, **kw)``, run in the forked process (here where there is none)."""
        if self._proc is None:
            mod = importlib.import_module(self.module)
            if self.warm is not None:
                self.warm()
                self.warm = None
            return getattr(mod, name)(*args, **kw)
        data = pickle.dumps((name, args, kw), protocol=pickle.HIGHEST_PROTOCOL)
        self._busy = True           # arguments that do not pickle raise above, not busy
        try:
            self._conn.send_bytes(data)
            status, value = self._conn.recv()
            self._busy = False
        except (EOFError, OSError):
            self._busy = False
            code = self._proc.exitcode if self._proc is not None else None
            raise RuntimeError(f"the process writing the report ended unexpectedly "
                               f"(exit code {code})") from None
        if status == "raised":
            raise value
        return value

    def close(self, interrupt: bool = False) -> None:
        """Tell the process to stop and wait for it (it ends at once when idle);
        ``interrupt``: interrupt what it is doing first (Ctrl-C: it cleans up what it was
        writing, as this process would)."""
        if self._proc is None:
            return
        proc, self._proc = self._proc, None
        if interrupt and self._busy:    # a Ctrl-C at the terminal reached it too
            proc.join(timeout=0.5)
            if proc.is_alive():
                os.kill(proc.pid, signal.SIGINT)
        try:
            self._conn.send(None)
        except OSError:
            pass
        self._conn.close()
        proc.join(timeout=30 if self._busy or not interrupt else 1)
        if proc.is_alive():             # importing, or stuck: nothing of its own to clean up
            proc.terminate()
            proc.join()

    def __enter__(self) -> Preloaded:
        return self

    def __exit__(self, kind, exc, tb) -> None:
        self.close(interrupt=kind is not None)
