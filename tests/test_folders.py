"""Output folders: armbench replaces only what it wrote, locks what it writes, and
finishes or undoes a replacement an interrupt left half done."""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from armbench.studies.folders import MARKER, OutputError, atomic_folder, claim_output, marker_kind
from helpers import cli_main, scenario_toml, tree

MINI = scenario_toml("mini", 0.2, 0.001, (0.05, 0.1),
                     '[[controllers]]\nname = "pid"\ntype = "pid"\n', integrator="check = false\n")


@pytest.fixture
def project(tmp_path):
    """A user's project folder holding a scenario file and a notes file."""
    (tmp_path / "s.toml").write_text(MINI)
    (tmp_path / "notes.txt").write_text("mine")
    return tmp_path


@pytest.mark.parametrize("target", [".", "..", "~", "here", "foreign", "inputs"])
def test_out_never_deletes_a_folder_armbench_did_not_write(project, target, monkeypatch):
    monkeypatch.setenv("HOME", str(project / "home"))
    (project / "home").mkdir()
    (project / "home" / "keep.txt").write_text("home file")
    (project / "foreign").mkdir()
    (project / "foreign" / "thesis.tex").write_text("x")
    (project / "inputs").mkdir()
    (project / "inputs" / "s.toml").write_text(MINI)
    scen = {"inputs": "inputs/s.toml"}.get(target, "s.toml")
    out = {"~": str(project / "home"), "here": str(project)}.get(target, target)
    before = tree(project.parent) if target == ".." else tree(project)
    code, _, err = cli_main("run", "--no-figures", scen, "--out", out, cwd=project)
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith("error: --out")
    after = tree(project.parent) if target == ".." else tree(project)
    assert after == before


def test_out_refuses_results_of_another_kind(project, tmp_path):
    mc = project / "mc"
    mc.mkdir()
    (mc / MARKER).write_text(json.dumps({"kind": "montecarlo"}))
    (mc / "chunks").mkdir()
    (mc / "chunks" / "chunk-00000.parquet").write_bytes(b"data")
    before = tree(mc)
    code, _, err = cli_main("run", "--no-figures", "s.toml", "--out", "mc", cwd=project)
    assert code == 2 and "armbench montecarlo" in err
    assert tree(mc) == before
    code, _, err = cli_main("montecarlo", "s.toml", "--out", "r", "--samples", "1", cwd=project)
    assert code == 0, err
    assert marker_kind(project / "r") == "montecarlo"
    code, _, err = cli_main("paper", "--out", "r", cwd=project)
    assert code == 2 and "armbench montecarlo" in err


def test_rerun_replaces_its_own_folder_and_an_empty_one(project):
    (project / "empty").mkdir()
    for out in ("empty", "empty", "new/deeper"):
        code, _, err = cli_main("run", "--no-figures", "s.toml", "--out", out, cwd=project)
        assert code == 0, err
        assert marker_kind(project / out) == "run"
    assert not [p for p in project.iterdir() if p.name.startswith(".")]


def test_interrupted_replacement_is_restored_or_finished(project):
    assert cli_main("run", "--no-figures", "s.toml", "--out", "res", cwd=project)[0] == 0
    # an interrupt between the two renames: the old results only in .res.old-<pid>
    os.replace(project / "res", project / ".res.old-4242")
    code, _, err = cli_main("run", "--no-figures", "s.toml", "--out", "res", cwd=project)
    assert code == 0 and "restored" in err
    assert marker_kind(project / "res") == "run" and (project / "res" / "metrics.json").exists()
    assert not (project / ".res.old-4242").exists()
    # the replacement had completed but the old copy was not yet removed
    (project / ".res.old-77").mkdir()
    (project / ".res.old-77" / MARKER).write_text(json.dumps({"kind": "run"}))
    (project / ".res.partial-abc").mkdir()
    (project / ".res.partial-abc" / MARKER).write_text(json.dumps({"kind": "run"}))
    code, _, err = cli_main("run", "--no-figures", "s.toml", "--out", "res", cwd=project)
    assert code == 0 and "removed .res.old-77" in err and "removed .res.partial-abc" in err
    assert sorted(p.name for p in project.iterdir()) == ["notes.txt", "res", "s.toml"]


def test_restored_folder_without_the_run_finishing(tmp_path):
    out = tmp_path / "r"
    with atomic_folder(out, "run") as stage:
        (stage / "a.txt").write_text("old")
    os.replace(out, tmp_path / ".r.old-12")
    notes = []
    with claim_output(out, "run", notes=notes):
        pass
    assert (out / "a.txt").read_text() == "old" and "restored" in notes[0]


def test_failed_block_leaves_the_old_folder(tmp_path):
    out = tmp_path / "r"
    with atomic_folder(out, "run") as stage:
        (stage / "a.txt").write_text("old")
    with pytest.raises(RuntimeError), atomic_folder(out, "run") as stage:
        (stage / "a.txt").write_text("new")
        raise RuntimeError("boom")
    assert (out / "a.txt").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]


_HOLD = """
import sys, time
from armbench.studies.folders import claim_output
with claim_output(sys.argv[1], "montecarlo"):
    print("held", flush=True)
    time.sleep(60)
"""


@pytest.mark.slow
def test_a_folder_being_written_is_locked_and_the_lock_dies_with_its_process(tmp_path):
    out = tmp_path / "mc"
    holder = subprocess.Popen([sys.executable, "-c", _HOLD, str(out)], stdout=subprocess.PIPE,
                              text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(OutputError, match=f"another armbench run \\(pid {holder.pid} "):
            with claim_output(out, "montecarlo"):
                pass
        code, _, err = cli_main("montecarlo", "--out", out, "--samples", "1")
        assert code == 2 and f"pid {holder.pid}" in err and err.count("\n") == 1
    finally:
        holder.kill()      # SIGKILL: no clean-up runs, the OS drops the lock
        holder.wait()
    deadline = time.time() + 10
    while True:
        try:
            with claim_output(out, "montecarlo"):
                break
        except OutputError:
            assert time.time() < deadline
            time.sleep(0.05)


def test_tune_checks_its_output_before_the_sweep(tmp_path, monkeypatch):
    import armbench.studies.tuning as tuning

    def no_sweep():
        raise AssertionError("the sweep ran before the output was checked")

    monkeypatch.setattr(tuning, "mpc_weight_sweep", no_sweep)
    (tmp_path / "ro").mkdir()
    (tmp_path / "ro").chmod(0o500)
    (tmp_path / "mine.json").write_text("{}")
    try:
        for target, msg in (("ro/t.json", "not writable"), ("missing/t.json", "does not exist"),
                            ("mine.json", "not written by armbench"), (".", "is a folder")):
            if target.startswith("ro") and os.access(tmp_path / "ro", os.W_OK):
                continue    # running as a user who may write anywhere
            code, _, err = cli_main("tune", "mpc", "--out", target, cwd=tmp_path)
            assert code == 2 and msg in err, (target, err)
    finally:
        (tmp_path / "ro").chmod(0o700)


def test_fis_export_overwrites_nothing_else(tmp_path):
    code, out, _ = cli_main("fis", "export", "--out", tmp_path)
    assert code == 0 and len(out.splitlines()) == 2
    first = tree(tmp_path)
    assert cli_main("fis", "export", "--out", tmp_path)[0] == 0       # same content: fine
    p = tmp_path / "K1_scheduler.fis"
    p.write_text("% my own edits\n" + p.read_text())
    before = tree(tmp_path)
    code, _, err = cli_main("fis", "export", "--out", tmp_path)
    assert code == 2 and "other content" in err
    assert tree(tmp_path) == before != first


def test_marker_names_the_kind(tmp_path):
    with atomic_folder(tmp_path / "p", "paper") as stage:
        assert Path(stage, MARKER).exists()
    assert marker_kind(tmp_path / "p") == "paper"
    assert marker_kind(tmp_path) is None


def test_a_results_folder_holding_anything_else_is_not_replaced(project):
    assert cli_main("run", "--no-figures", "s.toml", "--out", "nest", cwd=project)[0] == 0
    assert cli_main("montecarlo", "s.toml", "--out", "nest/mc", "--samples", "1", "--threads", "1",
                    cwd=project)[0] == 0
    (project / "nest" / "notes.txt").write_text("mine")
    before = tree(project / "nest")
    code, _, err = cli_main("run", "--no-figures", "s.toml", "--out", "nest", cwd=project)
    assert code == 2 and "which armbench did not write there" in err
    assert tree(project / "nest") == before


def test_links_lock_the_real_folder_and_are_written_through(project):
    (project / "real").mkdir()
    (project / "link").symlink_to(project / "real")
    with claim_output(project / "real", "run"):
        code, _, err = cli_main("run", "--no-figures", "s.toml", "--out", "link", cwd=project)
    assert code == 2 and "another armbench run" in err
    code, _, err = cli_main("run", "--no-figures", "s.toml", "--out", "link", cwd=project)
    assert code == 0, err
    assert (project / "link").is_symlink() and marker_kind(project / "real") == "run"
    # a link where the lock file goes is never followed
    (project / "precious.txt").write_text("precious")
    (project / ".lk.lock").symlink_to(project / "precious.txt")
    code, _, err = cli_main("run", "--no-figures", "s.toml", "--out", "lk", cwd=project)
    assert code == 2 and "it is a link" in err
    assert (project / "precious.txt").read_text() == "precious"


def test_replacement_keeps_the_folder_permissions(project):
    (project / "r").mkdir(mode=0o755)
    (project / "r").chmod(0o751)
    assert cli_main("run", "--no-figures", "s.toml", "--out", "r", cwd=project)[0] == 0
    assert (project / "r").stat().st_mode & 0o777 == 0o751


def test_interrupted_fresh_run_leaves_no_stale_summary(project, monkeypatch):
    import armbench.studies.montecarlo as mc

    out = project / "mc"
    assert cli_main("montecarlo", "s.toml", "--out", out, "--samples", "2", "--threads", "1",
                    cwd=project)[0] == 0
    assert (out / "summary.json").exists()

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(mc, "_run_local", interrupted)
    code, _, _ = cli_main("montecarlo", "s.toml", "--out", out, "--samples", "4", "--seed", "2",
                          "--fresh", "--threads", "1", cwd=project)
    assert code == 130
    assert not any((out / f).exists() for f in ("samples.parquet", "summary.json", "summary.md"))
    assert not list((out / "figures").glob("*.png"))


def test_disk_errors_are_one_line_exit_2(project, monkeypatch):
    import errno

    import armbench.studies.run as run

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device", "metrics.json")

    monkeypatch.setattr(run, "write_json", full)
    code, _, err = cli_main("run", "--no-figures", "s.toml", "--out", "r", cwd=project)
    last = err.splitlines()[-1]
    assert code == 2 and last == "error: cannot write or read metrics.json: No space left on device"
    assert not (project / "r").exists() and not list(project.glob(".r.*"))
