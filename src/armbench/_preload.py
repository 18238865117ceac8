"""A module loaded in a process forked early, its functions called there later.

``armbench paper`` spends its first second on one core: starting numba's compiler and
loading the kernels, which the run workers it forks then inherit.  The report's writers
load matplotlib (about 0.4 s of CPU), and so do the figure workers forked from the
process that writes the report.  :class:`Preloaded` forks a process at the start that
imports the writers (and runs ``warm``) on the other core while this one starts, and
waits; :meth:`Preloaded.call` then sends it the arguments (pickled), runs the function
there and returns its result here, or raises here what it raised there.
:meth:`Preloaded.ahead` sends a call without waiting for it (work that saves time later,
done there while this process goes on); the next call first collects its answer.  Where
processes cannot fork, the module is imported here, at the first call, and nothing runs
ahead.

Signals (held back over the fork, so that none reaches the process before its own
handlers are set): it ignores Ctrl-C (SIGINT) except during a call (and then too where
its caller ignores it, as a background job does); during a call the
first SIGINT or SIGTERM interrupts it (``KeyboardInterrupt``: what it was writing is
cleaned up, as armbench's commands do) and any further one is ignored, so that the
clean-up itself is not cut short.  Idle, SIGTERM ends it.  On Linux the kernel sends it
SIGTERM when the process that made it ends (a SIGKILL included), so it never writes on
after its caller, whose lock on the output folder is gone then; elsewhere it checks
while idle.
"""

from __future__ import annotations

import atexit
import importlib
import multiprocessing as mp
import os
import pickle
import reprlib
import signal
import sys
import threading
import traceback
from collections.abc import Callable
from typing import Any, NoReturn

from ._system import forking

__all__ = ["Preloaded"]

#: The signals held back while the process forks (where signals can be held).
_HELD = {signal.SIGINT, signal.SIGTERM} if hasattr(signal, "pthread_sigmask") else set()


def _interrupt_once(signum, frame) -> None:
    """The first SIGINT or SIGTERM of a call: interrupt it, and ignore any further one."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    raise KeyboardInterrupt


def _end_with_caller() -> None:
    """Linux: SIGTERM to this process when the thread that forked it ends (the caller's
    main thread: its process)."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass


def _passable(answer: tuple) -> tuple:
    """``answer``, or where it would not pickle and unpickle whole, what can be said of it."""
    try:
        pickle.loads(pickle.dumps(answer, protocol=pickle.HIGHEST_PROTOCOL))
        return answer
    except Exception as exc:           # noqa: BLE001 -- said instead
        what = answer[1]
        kind = type(what).__name__
        text = str(what) if isinstance(what, BaseException) else reprlib.repr(what)
        return ("raised", RuntimeError(f"{kind}: {text} (it could not be passed back: {exc})"))


def _serve(conn, mine, module: str, warm: Callable[[], None] | None, from_main: bool,
           int_ignored: bool = False) -> None:
    """The forked process: import, warm, then answer calls until told to stop.
    ``int_ignored``: the caller ignores SIGINT (a background job's), and so does this."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if _HELD:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, _HELD)
    mine.close()           # the caller's end: its end of file is then the caller's exit
    parent = os.getppid()
    if from_main:          # forked from another thread, that thread's end would count
        _end_with_caller()
    if os.getppid() != parent:
        return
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
            data = conn.recv_bytes()
        except (EOFError, OSError):     # the caller is gone
            return
        if not data:                    # told to stop
            return
        name = "call"
        try:
            signal.signal(signal.SIGINT, signal.SIG_IGN if int_ignored else _interrupt_once)
            signal.signal(signal.SIGTERM, _interrupt_once)
            try:
                name, args, kw = pickle.loads(data)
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
            conn.send(_passable(answer))
        except OSError:                 # the caller is gone
            return


def _end(conn, proc, sending: threading.Thread | None = None) -> None:
    """End a process at once (idle, or running ahead): it first, then the thread sending
    it a request (whose write fails once its reader is gone), then this end of the pipe,
    so that no write can go to a closed (or reused) descriptor."""
    proc.terminate()
    proc.join()
    if sending is not None:
        sending.join(timeout=10)
    conn.close()


def _stop(conn, proc) -> None:
    """End an idle process."""
    try:
        conn.send_bytes(b"")
    except OSError:
        pass
    conn.close()
    proc.join(timeout=30)
    if proc.is_alive():
        proc.terminate()
        proc.join()


class Preloaded:
    """``module`` imported (then ``warm()`` run) in a process forked now; see the module
    docstring.  Use it as a context manager, or :meth:`close` it: the process ends.  One
    call at a time (it is not for several threads)."""

    def __init__(self, module: str, warm: Callable[[], None] | None = None) -> None:
        self.module = module
        self.warm = warm
        self._proc = self._conn = None
        self._busy = self._closed = False
        self._ahead: list[str] = []     # calls sent ahead, their answers not read yet
        self._sending: threading.Thread | None = None
        if "fork" not in mp.get_all_start_methods() or mp.current_process().daemon:
            return                      # imported here, at the first call
        ctx = mp.get_context("fork")
        mine, theirs = ctx.Pipe()
        # not a daemon: it forks workers of its own (the figures')
        main = threading.current_thread() is threading.main_thread()
        ignored = signal.getsignal(signal.SIGINT) is signal.SIG_IGN
        proc = ctx.Process(target=_serve, args=(theirs, mine, module, warm, main, ignored),
                           name="armbench-report")
        # held back over the fork: the process takes them once its own handlers are set
        mask = signal.pthread_sigmask(signal.SIG_BLOCK, _HELD) if _HELD else None
        try:
            with forking():             # its collections walk only what it makes
                proc.start()
        except OSError:                 # no process to be had: imported here instead
            mine.close()
            return
        finally:
            theirs.close()
            if mask is not None:
                signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        self._proc, self._conn = proc, mine
        # one never closed is stopped at exit, before multiprocessing would wait for it
        self._at_exit = self._end_at_exit
        atexit.register(self._at_exit)

    def call(self, name: str, *args: Any, **kw: Any) -> Any:
        """``module.name(*args, **kw)``, run in the forked process (here where there is none).
        The calls sent :meth:`ahead` are answered first: what one of them raised is raised
        here, before this call is sent."""
        if self._closed:
            raise RuntimeError(f"{self.module}: called after it was closed")
        if self._proc is None:
            mod = importlib.import_module(self.module)
            if self.warm is not None:
                self.warm()
                self.warm = None
            return getattr(mod, name)(*args, **kw)
        if self._busy:                  # a call before was interrupted: its answer is due
            raise RuntimeError(f"{self.module}: a call was interrupted; close it")
        self._sent()
        failed = None
        while self._ahead:
            status, value = self._answer(self._ahead[0])
            self._ahead.pop(0)
            if status == "raised" and failed is None:
                failed = value
        if failed is not None:
            raise failed
        data = pickle.dumps((name, args, kw), protocol=pickle.HIGHEST_PROTOCOL)
        self._busy = True           # arguments that do not pickle raise above, not busy
        try:
            self._conn.send_bytes(data)
            del data
        except OSError:
            self._ended()
        status, value = self._answer(name)
        self._busy = False
        if status == "raised":
            raise value
        return value

    def ahead(self, name: str, *args: Any, **kw: Any) -> bool:
        """Send ``module.name(*args, **kw)`` to the forked process and return at once: it
        runs there while this process goes on, and the next :meth:`call` collects its
        answer (raising what it raised).  For work that only saves time later and leaves
        nothing behind (it is ended at once where this process unwinds from an error):
        where there is no forked process nothing runs, and ``False`` is returned."""
        if self._closed:
            raise RuntimeError(f"{self.module}: called after it was closed")
        if self._proc is None:
            return False
        if self._busy:
            raise RuntimeError(f"{self.module}: a call was interrupted; close it")
        data = pickle.dumps((name, args, kw), protocol=pickle.HIGHEST_PROTOCOL)
        self._sent()
        # sent from a thread: a request larger than the pipe's buffer would otherwise wait
        # here until the process, perhaps still importing, reads it
        self._sending = threading.Thread(target=self._send, args=(data,), daemon=True,
                                         name="armbench-report-ahead")
        self._sending.start()
        self._ahead.append(name)
        return True

    def _send(self, data: bytes) -> None:
        try:
            self._conn.send_bytes(data)
        except (OSError, TypeError, ValueError):   # the process is gone (or this end closed
            pass                                    # as it ended): the answer's read says so

    def _sent(self) -> None:
        """Wait until a request sent :meth:`ahead` is in the pipe whole."""
        if self._sending is not None:
            self._sending.join()
            self._sending = None

    def _end_at_exit(self) -> None:
        """At this interpreter's exit, end a process never closed."""
        if self._proc is not None:
            _end(self._conn, self._proc, self._sending)

    def _ended(self) -> NoReturn:
        code = self._proc.exitcode if self._proc is not None else None
        raise RuntimeError(f"the process writing the report ended unexpectedly "
                           f"(exit code {code})") from None

    def _answer(self, name: str) -> tuple[str, Any]:
        """The next answer from the forked process: ``("ok", value)`` or ``("raised", error)``."""
        try:
            answer = self._conn.recv_bytes()
        except (EOFError, OSError):
            self._ended()
        try:
            return pickle.loads(answer)
        except Exception as exc:       # noqa: BLE001 -- said instead
            raise RuntimeError(f"{name}: its answer could not be read here ({exc})") from None

    def close(self, interrupt: bool = False) -> None:
        """Tell the process to stop and wait for it (it ends at once when idle);
        ``interrupt`` (this process is unwinding from an error or Ctrl-C): interrupt a
        call under way (it cleans up what it was writing), and end an idle process at
        once, whatever it was importing."""
        self._closed = True
        if self._proc is None:
            return
        proc, self._proc = self._proc, None
        atexit.unregister(self._at_exit)
        if interrupt and self._busy:    # a Ctrl-C at the terminal reached it too
            proc.join(timeout=0.5)
            if proc.is_alive():         # SIGTERM: interrupts a call whatever SIGINT does
                os.kill(proc.pid, signal.SIGTERM)     # ignored if it is already unwinding
            self._conn.close()          # (no request is being sent: a call waits for that)
            proc.join(timeout=30)
            if proc.is_alive():
                proc.terminate()
                proc.join()
            return
        if interrupt:                   # idle, or running ahead (which writes nothing)
            _end(self._conn, proc, self._sending)
            return
        self._sent()
        _stop(self._conn, proc)

    def __enter__(self) -> Preloaded:
        return self

    def __exit__(self, kind, exc, tb) -> None:
        self.close(interrupt=kind is not None)
