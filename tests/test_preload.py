"""A module loaded in a process forked early (``armbench paper``'s report writers)."""

from __future__ import annotations

import multiprocessing as mp
import os
import sys

import pytest

from armbench._preload import Preloaded


def _set_flag() -> None:
    os.environ["ARMBENCH_PRELOAD_TEST"] = "warmed"


def test_a_call_runs_in_the_forked_process_after_its_warm_up():
    with Preloaded("os", warm=_set_flag) as p:
        assert p.call("getpid") != os.getpid()
        assert p.call("getenv", "ARMBENCH_PRELOAD_TEST") == "warmed"
        assert p.call("getenv", "ARMBENCH_PRELOAD_TEST", default="x") == "warmed"
    assert "ARMBENCH_PRELOAD_TEST" not in os.environ      # here: untouched
    assert p._proc is None


def test_what_it_raises_is_raised_here_with_where():
    with Preloaded("math") as p:
        with pytest.raises(ValueError, match="math domain error") as e:
            p.call("sqrt", -1.0)
        assert any("in the report's process" in n for n in e.value.__notes__)
        assert p.call("sqrt", 4.0) == 2.0          # and it goes on answering


def test_an_import_error_is_raised_at_the_call():
    with Preloaded("armbench._no_such_module") as p:
        with pytest.raises(ModuleNotFoundError, match="_no_such_module"):
            p.call("anything")


def test_an_answer_that_does_not_pickle_is_named():
    with Preloaded("threading") as p:
        with pytest.raises(RuntimeError, match="lock.*could not be passed back"):
            p.call("Lock")


def test_arguments_that_do_not_pickle_raise_here_and_it_goes_on():
    import threading

    with Preloaded("builtins") as p:
        with pytest.raises(TypeError, match="lock"):
            p.call("id", threading.Lock())
        assert not p._busy
        assert p.call("len", [1, 2]) == 2


def test_a_process_that_died_is_said_so():
    p = Preloaded("os")
    p._proc.kill()
    p._proc.join()
    with pytest.raises(RuntimeError, match="ended unexpectedly"):
        p.call("getpid")
    p.close()


def _long_warm_up() -> None:
    import time

    time.sleep(600)


def test_closed_it_ends_by_itself_and_interrupted_at_once():
    """Closed, it is told to stop and ends by itself; closed on an error, it is ended at
    once, not waited for (its warm-up would take 600 s; a stop waits up to 30 s)."""
    import time

    p = Preloaded("os")
    assert p.call("getpid") > 0
    proc = p._proc
    p.close()
    assert proc.exitcode == 0            # told to stop
    with pytest.raises(RuntimeError, match="after it was closed"):
        p.call("getpid")
    p = Preloaded("os", warm=_long_warm_up)
    proc = p._proc
    t = time.monotonic()
    p.close(interrupt=True)
    assert proc.exitcode != 0
    assert time.monotonic() - t < 20     # ended, not waited for


def test_without_fork_the_module_loads_here(monkeypatch):
    monkeypatch.setattr(mp, "get_all_start_methods", lambda: ["spawn"])
    with Preloaded("os", warm=_set_flag) as p:
        assert p.call("getpid") == os.getpid()
    assert os.environ.pop("ARMBENCH_PRELOAD_TEST") == "warmed"


def test_a_busy_call_is_interrupted_and_ends_by_itself():
    """Ctrl-C here during a call there (this process is then where a KeyboardInterrupt left
    :meth:`Preloaded.call`): the call is interrupted (SIGINT, as at a terminal) and the
    process returns by itself (exit code 0), instead of being killed after the wait."""
    p = Preloaded("time")
    assert p.call("sleep", 0) is None
    p._conn.send(("sleep", (600,), {}))
    p._busy = True
    proc = p._proc
    p.close(interrupt=True)
    assert proc.exitcode == 0


@pytest.mark.slow       # a short study, and its folder written in a fresh process
@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="needs sched_setaffinity")
@pytest.mark.parametrize("handed", [True, False])
def test_the_paper_report_loads_no_kernel_given_the_fuzzy_values(tmp_path, handed):
    """``armbench paper``'s report process is forked before numba starts: handed the
    fuzzy figures' values, it writes the whole folder (figures too) without starting
    numba's compiler (which costs about as much as matplotlib's import); not handed them,
    it computes them, and starts it."""
    import pickle
    import subprocess
    import sys

    from armbench.report.fuzzy_data import fuzzy_curves, paper_fuzzy
    from armbench.studies.paper import run_paper_study
    from armbench.studies.scenario import load_scenario
    from helpers import scenario_toml

    f = tmp_path / "s.toml"
    f.write_text(scenario_toml("short", 1.0, 0.001, (0.4, 0.6), '[[controllers]]\nname = "fuzzy"'
                               '\ntype = "fuzzy"\n[[controllers]]\nname = "pid"\ntype = "pid"\n'))
    st = run_paper_study(load_scenario(f), robustness_samples=0, variants=False, workers=1)
    curves = fuzzy_curves(paper_fuzzy(st)) if handed else None
    (tmp_path / "st.pkl").write_bytes(pickle.dumps((st, curves)))
    # one core: the figures are drawn in that process (figure_pool), where it is seen
    code = ("import os, pickle, sys\nos.sched_setaffinity(0, {0})\n"
            "import armbench.report.write as w\n"
            f"st, c = pickle.loads(open({str(tmp_path / 'st.pkl')!r}, 'rb').read())\n"
            f"w.write_paper_outputs(st, {str(tmp_path / 'out')!r}, fuzzy=c)\n"
            "print('numba.np.arraymath' in sys.modules)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == [str(not handed)]
    assert (tmp_path / "out" / "figures" / "fig_surfaces.svg").exists()
    assert (tmp_path / "out" / "figures" / "fig02_03_membership.png").exists()


def _announce_and_sleep(path: str) -> None:
    import time
    from pathlib import Path

    Path(path).write_text("in the call")
    time.sleep(600)


def test_sigterm_during_a_call_interrupts_it_as_ctrl_c_does(tmp_path):
    """SIGTERM to every process of the command (a service manager's stop) interrupts the
    call, so that what it was writing is cleaned up; the process then returns by itself."""
    import pickle
    import signal
    import time

    p = Preloaded(__name__)
    flag = tmp_path / "flag"
    p._conn.send_bytes(pickle.dumps(("_announce_and_sleep", (str(flag),), {})))
    p._busy = True
    while not flag.exists():
        time.sleep(0.01)
    proc = p._proc
    os.kill(proc.pid, signal.SIGTERM)
    proc.join(30)
    assert proc.exitcode == 0
    p.close()


def test_a_worker_ends_once_its_parent_is_gone(tmp_path):
    """``end_with_parent``: a worker whose parent was killed (SIGKILL) ends by itself
    instead of waiting for ever on its pool's queue."""
    import signal
    import subprocess
    import sys
    import time

    pidfile = tmp_path / "child"
    code = ("import os, sys, time\nfrom armbench._system import end_with_parent\n"
            "pid = os.fork()\n"
            "if pid == 0:\n"
            "    end_with_parent(0.05)\n"
            f"    open({str(pidfile)!r}, 'w').write(str(os.getpid()))\n"
            "    time.sleep(600)\n"
            "    os._exit(0)\n"
            "time.sleep(600)\n")
    parent = subprocess.Popen([sys.executable, "-c", code])
    while not (pidfile.exists() and pidfile.read_text()):
        time.sleep(0.01)
    child = int(pidfile.read_text())
    parent.send_signal(signal.SIGKILL)
    parent.wait()
    stat = f"/proc/{child}/stat"
    for _ in range(1000):                # it checks every 0.05 s
        try:
            os.kill(child, 0)
        except ProcessLookupError:
            break
        if os.path.exists(stat) and open(stat).read().split(")")[-1].split()[0] == "Z":
            break                        # ended, not yet reaped by its new parent
        time.sleep(0.01)
    else:
        os.kill(child, signal.SIGKILL)
        raise AssertionError("the worker outlived its parent by 10 s")


def _cannot_be_made_again(*args):
    raise TypeError("cannot be made again")


class _Unloadable:
    """Pickles, but does not unpickle."""

    def __reduce__(self):
        return (_cannot_be_made_again, ())

    def __repr__(self):
        return "<an unloadable answer>"


def _unloadable() -> _Unloadable:
    return _Unloadable()


def _forty_two() -> int:
    return 42


def test_an_answer_that_does_not_unpickle_is_said_with_its_type():
    with Preloaded(__name__) as p:
        with pytest.raises(RuntimeError, match="_Unloadable: <an unloadable answer>.*"
                                               "cannot be made again"):
            p.call("_unloadable")
        assert p.call("_forty_two") == 42       # and it goes on answering


def test_a_request_it_cannot_read_is_raised_here_and_it_goes_on():
    """A class made here after the fork is not there: the call raises, the process stays."""
    p = Preloaded("builtins")
    late = type("_Late", (), {"__module__": __name__, "__qualname__": "_Late"})
    globals()["_Late"] = late
    try:
        with pytest.raises(AttributeError, match="_Late"):
            p.call("id", late())
        assert p.call("len", "abc") == 3
    finally:
        del globals()["_Late"]
        p.close()


def _sleep_then_clean(flag: str, done: str) -> None:
    import time
    from pathlib import Path

    Path(flag).write_text("in the call")
    try:
        time.sleep(600)
    except KeyboardInterrupt:
        t = time.monotonic()
        while time.monotonic() - t < 1.0:   # a clean-up that takes a while
            pass
        Path(done).write_text("cleaned up")
        raise


def test_ctrl_c_to_every_process_leaves_its_clean_up_uncut(tmp_path):
    """A terminal's Ctrl-C reaches both processes; this one then sends another to be sure
    (``close(interrupt=True)``): the second is ignored, the clean-up runs to its end."""
    import pickle
    import signal
    import time

    p = Preloaded(__name__)
    flag, done = tmp_path / "flag", tmp_path / "done"
    p._conn.send_bytes(pickle.dumps(("_sleep_then_clean", (str(flag), str(done)), {})))
    p._busy = True
    while not flag.exists():
        time.sleep(0.01)
    proc = p._proc
    os.kill(proc.pid, signal.SIGINT)          # the terminal's
    p.close(interrupt=True)                   # and ours, 0.5 s later
    assert proc.exitcode == 0
    assert done.read_text() == "cleaned up"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the kernel's parent-death signal")
def test_its_caller_killed_during_a_call_it_cleans_up_and_ends(tmp_path):
    """The caller SIGKILLed (its lock on the folder gone with it): the call is interrupted
    and cleans up, instead of writing on."""
    import signal
    import subprocess
    import time

    flag, done = tmp_path / "flag", tmp_path / "done"
    here = os.path.dirname(os.path.abspath(__file__))
    code = (f"import sys\nsys.path.insert(0, {here!r})\n"
            "from armbench._preload import Preloaded\n"
            "p = Preloaded('test_preload')\n"
            f"p.call('_sleep_then_clean', {str(flag)!r}, {str(done)!r})\n")
    caller = subprocess.Popen([sys.executable, "-c", code])
    while not flag.exists():
        time.sleep(0.01)
    caller.send_signal(signal.SIGKILL)
    caller.wait()
    for _ in range(1000):
        if done.exists():
            break
        time.sleep(0.01)
    assert done.read_text() == "cleaned up"


@pytest.mark.slow       # a short study through the command line
def test_armbench_paper_forks_the_report_process_before_the_compiler_starts(tmp_path):
    import subprocess

    from helpers import scenario_toml

    f = tmp_path / "s.toml"
    f.write_text(scenario_toml("short", 1.0, 0.001, (0.4, 0.6),
                               '[[controllers]]\nname = "pid"\ntype = "pid"\n'))
    code = ("import sys\nimport armbench.cli as c\nreal = c.Preloaded\n"
            "class P(real):\n"
            "    def __init__(self, *a, **k):\n"
            "        print('started:', 'numba.np.arraymath' in sys.modules)\n"
            "        super().__init__(*a, **k)\n"
            "c.Preloaded = P\n"
            "try:\n"
            f"    c.main(['paper', '--scenario', {str(f)!r}, '--out', {str(tmp_path / 'o')!r},"
            " '--robustness-samples', '0', '--compare-trials', '0'])\n"
            "except SystemExit as e:\n"
            "    assert not e.code, e.code\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "started: False" in r.stdout
    assert (tmp_path / "o" / "report.html").exists()


def _slow_warm_up() -> None:
    import time

    time.sleep(1.0)


def test_a_call_sent_ahead_runs_there_while_this_process_goes_on():
    """``ahead``: sent, it returns at once (a request larger than the pipe's buffer too,
    to a process still warming up); the next call collects its answer first, so the two
    run in order; without a forked process nothing runs ahead."""
    import time

    with Preloaded(__name__, warm=_slow_warm_up) as p:
        t = time.monotonic()
        assert p.ahead("_remember", "x" * 4_000_000)
        assert time.monotonic() - t < 0.5        # not waiting for the warm-up to read it
        assert p.call("_recall") == "x" * 4_000_000
        assert not p._ahead
    assert _REMEMBERED == []                     # here: untouched


_REMEMBERED: list = []


def _remember(value) -> None:
    _REMEMBERED.append(value)


def _recall():
    return _REMEMBERED[-1]


def test_what_a_call_sent_ahead_raised_is_raised_at_the_next_call():
    with Preloaded("math") as p:
        assert p.ahead("sqrt", -1.0)
        assert p.ahead("sqrt", 9.0)
        with pytest.raises(ValueError, match="math domain error"):
            p.call("sqrt", 4.0)             # not sent: the error first
        assert not p._ahead and not p._busy
        assert p.call("sqrt", 4.0) == 2.0


def test_without_fork_nothing_runs_ahead(monkeypatch):
    monkeypatch.setattr(mp, "get_all_start_methods", lambda: ["spawn"])
    with Preloaded(__name__) as p:
        assert p.ahead("_remember", "ahead") is False
        assert "ahead" not in _REMEMBERED


def test_closed_with_a_call_ahead_it_ends_and_on_an_error_at_once():
    """Closed with a call sent ahead, it is stopped once that call is done; closed on an
    error, it is ended at once (what runs ahead leaves nothing behind)."""
    import time

    p = Preloaded("time")
    assert p.ahead("sleep", 0.2)
    proc = p._proc
    p.close()
    assert proc.exitcode == 0
    p = Preloaded("time")
    assert p.ahead("sleep", 600)
    proc = p._proc
    t = time.monotonic()
    p.close(interrupt=True)
    assert proc.exitcode != 0 and time.monotonic() - t < 20


def test_where_the_caller_ignores_ctrl_c_so_does_it_during_a_call():
    """A background job ignores SIGINT: a SIGINT sent to its whole group does not cut the
    report's process's call short (the caller goes on, so must it)."""
    import signal
    import time

    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with Preloaded("time") as p:
            assert p.call("sleep", 0) is None
            assert p.ahead("sleep", 1.0)
            time.sleep(0.3)
            os.kill(p._proc.pid, signal.SIGINT)
            assert p.call("sleep", 0) is None        # still there, the call not cut short
    finally:
        signal.signal(signal.SIGINT, old)


def test_a_busy_call_is_interrupted_where_the_caller_ignores_ctrl_c():
    """Unwinding (here: a SIGTERM of a background job), the caller interrupts a busy call
    with SIGTERM, which a call takes whatever SIGINT does: it ends by itself at once
    instead of finishing what it was writing after the caller has let go of its lock."""
    import signal
    import time

    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        p = Preloaded("time")
        assert p.call("sleep", 0) is None
        p._conn.send_bytes(__import__("pickle").dumps(("sleep", (600,), {})))
        p._busy = True
        proc = p._proc
        t = time.monotonic()
        p.close(interrupt=True)
        assert proc.exitcode == 0 and time.monotonic() - t < 20
    finally:
        signal.signal(signal.SIGINT, old)


def test_ended_while_a_request_ahead_is_still_being_sent_nothing_is_raised(monkeypatch):
    """A request larger than the pipe's buffer, to a process still warming up, is being
    sent when this process unwinds: the process is ended, then the sending thread (its
    write fails), then the pipe closed; the thread raises nothing."""
    import threading

    raised: list = []
    monkeypatch.setattr(threading, "excepthook", lambda args: raised.append(args.exc_type))
    p = Preloaded("os", warm=_long_warm_up)
    assert p.ahead("getpid", "x" * 8_000_000)
    sending = p._sending
    p.close(interrupt=True)
    assert not sending.is_alive() and raised == []
