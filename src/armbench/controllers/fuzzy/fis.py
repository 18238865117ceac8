"""MATLAB ``.fis`` files (the text format of ``readfis``/``writeFIS``).

Sections ``[System]``, ``[Input<i>]``, ``[Output<i>]`` and ``[Rules]``; rule lines are
``<antecedent indices>, <consequent indices> (<weight>) : <connection>`` with 0 for
"any" and negative indices for NOT.  Numbers are written with Python's shortest
round-trip form, so ``read_fis(write_fis(fis))`` reproduces the system exactly.
Only Mamdani systems are read.  The armbench-only settings (``mode``, ``n_points``,
``no_fire``, ``clip_inputs``) are not part of the format; pass them to
:func:`read_fis` as keyword arguments.
"""

from __future__ import annotations

import re
from pathlib import Path

from .mamdani import FIS, MF, Rule, Variable

__all__ = ["FisFormatError", "dumps_fis", "loads_fis", "read_fis", "write_fis"]


class FisFormatError(ValueError):
    """A .fis file that cannot be read; the message names the line."""


def _num(v: float) -> str:
    r = repr(float(v))
    return r[:-2] if r.endswith(".0") else r


def _vec(vs) -> str:
    return "[" + " ".join(_num(v) for v in vs) + "]"


def dumps_fis(fis: FIS) -> str:
    """The .fis text of a system."""
    lines = ["[System]", f"Name='{fis.name}'", "Type='mamdani'", "Version=2.0",
             f"NumInputs={len(fis.inputs)}", f"NumOutputs={len(fis.outputs)}",
             f"NumRules={len(fis.rules)}", f"AndMethod='{fis.and_method}'",
             f"OrMethod='{fis.or_method}'", f"ImpMethod='{fis.imp_method}'",
             f"AggMethod='{fis.agg_method}'", f"DefuzzMethod='{fis.defuzz_method}'", ""]
    for kind, group in (("Input", fis.inputs), ("Output", fis.outputs)):
        for i, v in enumerate(group, 1):
            lines += [f"[{kind}{i}]", f"Name='{v.name}'", f"Range={_vec(v.range)}",
                      f"NumMFs={len(v.mfs)}"]
            lines += [f"MF{j}='{m.name}':'{m.type}',{_vec(m.params)}"
                      for j, m in enumerate(v.mfs, 1)]
            lines.append("")
    lines.append("[Rules]")
    for r in fis.rules:
        ant = " ".join(str(k) for k in r.antecedent)
        cons = " ".join(str(k) for k in r.consequent)
        lines.append(f"{ant}, {cons} ({_num(r.weight)}) : {r.connection}")
    return "\n".join(lines) + "\n"


def write_fis(fis: FIS, path: str | Path) -> Path:
    """Write ``fis`` as a .fis file."""
    path = Path(path)
    path.write_text(dumps_fis(fis))
    return path


_SECTION = re.compile(r"^\[(System|Input(\d+)|Output(\d+)|Rules)\]$")
_MF = re.compile(r"^'([^']*)'\s*:\s*'([^']*)'\s*,\s*\[([^\]]*)\]$")
_RULE = re.compile(r"^([-\d\s]+),([-\d\s]+)\(([^)]*)\)\s*:\s*(\d+)$")


def _parse_vec(s: str, where: str) -> list[float]:
    try:
        return [float(t) for t in s.replace(",", " ").split()]
    except ValueError:
        raise FisFormatError(f"{where}: expected numbers, got [{s}]") from None


def loads_fis(text: str, name: str = "<string>", **options) -> FIS:
    """Parse .fis text; ``options`` are extra :class:`FIS` fields (mode, n_points, ...)."""
    sections: dict[str, dict[str, str]] = {}
    rules: list[tuple[int, str]] = []
    current = None
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if not line or line.startswith(("%", "#")):
            continue
        m = _SECTION.match(line)
        if m:
            current = m.group(1)
            sections.setdefault(current, {})
            continue
        if current is None:
            raise FisFormatError(f"{name}:{lineno}: text before the first [section]")
        if current == "Rules":
            rules.append((lineno, line))
            continue
        if "=" not in line:
            raise FisFormatError(f"{name}:{lineno}: expected Key=Value, got {line!r}")
        k, v = line.split("=", 1)
        sections[current][k.strip()] = v.strip()
    if "System" not in sections:
        raise FisFormatError(f"{name}: no [System] section")
    system = sections["System"]

    def sval(key: str, default: str | None = None) -> str:
        if key not in system:
            if default is None:
                raise FisFormatError(f"{name}: [System] has no {key}")
            return default
        return system[key].strip("'\"")

    typ = sval("Type", "mamdani").lower()
    if typ != "mamdani":
        raise FisFormatError(f"{name}: Type={typ!r}; only mamdani systems are supported")

    def variables(kind: str, n: int) -> list[Variable]:
        out = []
        for i in range(1, n + 1):
            sec = sections.get(f"{kind}{i}")
            where = f"{name} [{kind}{i}]"
            if sec is None:
                raise FisFormatError(f"{where}: section missing")
            rng = _parse_vec(sec.get("Range", "").strip("[]"), f"{where} Range")
            nmf = int(sec.get("NumMFs", "0"))
            mfs = []
            for j in range(1, nmf + 1):
                spec = sec.get(f"MF{j}")
                mm = _MF.match(spec or "")
                if mm is None:
                    raise FisFormatError(f"{where} MF{j}: expected 'name':'type',[params]")
                try:
                    mfs.append(MF(mm.group(1), mm.group(2),
                                  tuple(_parse_vec(mm.group(3), f"{where} MF{j}"))))
                except ValueError as exc:
                    raise FisFormatError(f"{where} MF{j}: {exc}") from None
            try:
                out.append(Variable(sec.get("Name", f"{kind}{i}").strip("'\""),
                                    tuple(rng), tuple(mfs)))
            except ValueError as exc:
                raise FisFormatError(f"{where}: {exc}") from None
        return out

    nin = int(sval("NumInputs"))
    nout = int(sval("NumOutputs"))
    ins = variables("Input", nin)
    outs = variables("Output", nout)
    parsed = []
    for lineno, line in rules:
        m = _RULE.match(line)
        if m is None:
            raise FisFormatError(f"{name}:{lineno}: rule must look like '1 2, 3 (1) : 1'")
        ant = tuple(int(t) for t in m.group(1).split())
        cons = tuple(int(t) for t in m.group(2).split())
        if len(ant) != nin or len(cons) != nout:
            raise FisFormatError(f"{name}:{lineno}: rule needs {nin} antecedent and {nout} "
                                 "consequent indices")
        parsed.append(Rule(ant, cons, float(m.group(3)), int(m.group(4))))
    try:
        return FIS(sval("Name", "fis"), tuple(ins), tuple(outs), tuple(parsed),
                   and_method=sval("AndMethod", "min"), or_method=sval("OrMethod", "max"),
                   imp_method=sval("ImpMethod", "min"), agg_method=sval("AggMethod", "max"),
                   defuzz_method=sval("DefuzzMethod", "centroid"), **options)
    except ValueError as exc:
        raise FisFormatError(f"{name}: {exc}") from None


def read_fis(path: str | Path, **options) -> FIS:
    """Read a .fis file; ``options`` are extra :class:`FIS` fields (mode, n_points, ...)."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise FisFormatError(f"{path}: cannot be read ({exc.strerror})") from None
    return loads_fis(text, str(path), **options)
