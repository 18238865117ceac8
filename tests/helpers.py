"""Shared test helpers: the CLI as a subprocess and small scenario files."""

import subprocess
import sys


def run_cli(*args, cwd=None):
    """``python -m armbench ARGS``, output captured."""
    return subprocess.run([sys.executable, "-m", "armbench", *args], capture_output=True,
                          text=True, cwd=cwd)


def scenario_toml(name: str, t_final: float, step: float, window: tuple[float, float],
                  body: str = "", integrator: str = "", disturbance: str = "") -> str:
    """A short paper-like scenario: RK4 at ``step``, the paper's signals with the
    disturbance on ``window``; ``body`` adds tables (controllers, uncertainty)."""
    return (f'name = "{name}"\nt_final = {t_final!r}\n[integrator]\nmethod = "rk4"\n'
            f"step = {step!r}\n{integrator}[[reference.terms]]\nkind = \"paper_reference\"\n"
            f"[[disturbance.terms]]\nkind = \"paper_disturbance\"\nt_on = {window[0]!r}\n"
            f"t_off = {window[1]!r}\n{disturbance}{body}")
