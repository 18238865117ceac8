"""MATLAB ``.fis`` files (the text format of ``readfis``/``writeFIS``).

Sections ``[System]``, ``[Input<i>]``, ``[Output<i>]`` and ``[Rules]``; rule lines are
``<antecedent indices>, <consequent indices> (<weight>) : <connection>`` with 0 for
"any" and negative indices for NOT.  Numbers are written with Python's shortest
round-trip form, so ``read_fis(write_fis(fis))`` reproduces the system exactly.
Mamdani and Sugeno (``Type='sugeno'``, output functions ``constant`` and ``linear``)
systems are read and written.  What MATLAB's reader accepts is accepted: rule indices
written with decimals (``1.000 2.000, 1.000 (1.000) : 1``, as fuzzylite writes them), a
``trimf`` padded to four parameters, an empty method (``AndMethod=''``: MATLAB's default).
Hedged rule indices (a fractional index) are refused with a line naming the feature.
An input with ``NumMFs=0`` (MATLAB's ``slcp1``, ``slcpp1``, ``sltbu_fl``) takes part in no
rule: every rule's index for it must be 0.  An output with a one-point ``Range=[c c]``
(MATLAB's ``juggler``) is read: a Sugeno output does not use its range, a Mamdani one is
``c`` wherever a rule fires for it (as MATLAB's sampled defuzzification, all samples at
``c``, gives).
The armbench-only settings (``mode``, ``n_points``,
``no_fire``, ``clip_inputs``) are not part of the format; pass them to
:func:`read_fis` as keyword arguments.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

from ..._io import decode_text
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
    lines = ["[System]", f"Name='{fis.name}'", f"Type='{fis.type}'", "Version=2.0",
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
_RULE = re.compile(r"^([-+\d.eE\s]+),([-+\d.eE\s]+)\(([^)]*)\)\s*:\s*([-+\d.eE]+)\s*$")
_DEFAULTS = {"AndMethod": "min", "OrMethod": "max", "ImpMethod": "min", "AggMethod": "max",
             "DefuzzMethod": "centroid"}
_SUGENO_DEFAULTS = {**_DEFAULTS, "ImpMethod": "prod", "AggMethod": "sum", "DefuzzMethod": "wtaver"}


def _indices(text: str, at: str, what: str) -> tuple[int, ...]:
    """Rule indices written as integers or decimals (``2``, ``2.000``); hedges refused."""
    out = []
    for tok in text.split():
        try:
            v = float(tok)
        except ValueError:
            raise FisFormatError(f"{at}: {what} index {tok!r} is not a number") from None
        if not math.isfinite(v) or v != round(v):
            raise FisFormatError(f"{at}: {what} index {tok} has a fractional part: hedged rule "
                                 "indices (very, somewhat) are not supported")
        out.append(int(round(v)))
    return tuple(out)


def _parse_vec(s: str, where: str) -> list[float]:
    try:
        vals = [float(t) for t in s.replace(",", " ").split()]
    except ValueError:
        raise FisFormatError(f"{where}: expected numbers, got [{s}]") from None
    if not all(math.isfinite(v) for v in vals):
        raise FisFormatError(f"{where}: expected finite numbers, got [{s}]")
    return vals


def _int(v: tuple[str, int] | None, where: str, field_: str, lo: int = 0) -> int:
    """An integer field ``(value, line)``; errors name the line and the field."""
    if v is None:
        raise FisFormatError(f"{where}: no {field_}")
    text, lineno = v
    try:
        n = int(text.strip().strip("'\""))
    except ValueError:
        raise FisFormatError(f"{where}, line {lineno}: {field_} must be an integer, "
                             f"got {text!r}") from None
    if n < lo:
        raise FisFormatError(f"{where}, line {lineno}: {field_} must be >= {lo}, got {n}")
    return n


def loads_fis(text: str, name: str = "<string>", **options) -> FIS:
    """Parse .fis text; ``options`` are extra :class:`FIS` fields (mode, n_points, ...).

    Strict: every count (``NumInputs``, ``NumOutputs``, ``NumRules``, each ``NumMFs``)
    must match the sections, functions and rule lines present, every number must parse
    and every rule index must name a membership function; a :class:`FisFormatError`
    names the file, the line and the field otherwise.
    """
    text = text.removeprefix("\ufeff")
    sections: dict[str, dict[str, tuple[str, int]]] = {}
    heads: dict[str, int] = {}
    rules: list[tuple[int, str]] = []
    current = None
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if not line or line.startswith(("%", "#")):
            continue
        m = _SECTION.match(line)
        if m:
            current = m.group(1)
            if current in sections:
                raise FisFormatError(f"{name}, line {lineno}: section [{current}] repeated")
            sections[current] = {}
            heads[current] = lineno
            continue
        if current is None:
            raise FisFormatError(f"{name}, line {lineno}: text before the first [section]")
        if current == "Rules":
            rules.append((lineno, line))
            continue
        if "=" not in line:
            raise FisFormatError(f"{name}, line {lineno}: expected Key=Value, got {line!r}")
        k, v = line.split("=", 1)
        k = k.strip()
        if k in sections[current]:
            raise FisFormatError(f"{name}, line {lineno}: {k} repeated in [{current}] (first on "
                                 f"line {sections[current][k][1]})")
        sections[current][k] = (v.strip(), lineno)
    if "System" not in sections:
        raise FisFormatError(f"{name}: no [System] section")
    system = sections["System"]

    def sval(key: str, default: str | None = None) -> str:
        if key not in system:
            if default is None:
                raise FisFormatError(f"{name} [System]: no {key}")
            return default
        return system[key][0].strip("'\"")

    typ = sval("Type", "mamdani").lower() or "mamdani"
    if typ not in ("mamdani", "sugeno"):
        raise FisFormatError(f"{name}, line {system['Type'][1]}: Type={typ!r}; "
                             "mamdani and sugeno systems are supported")
    defaults = _SUGENO_DEFAULTS if typ == "sugeno" else _DEFAULTS

    def method(key: str) -> str:
        return sval(key, defaults[key]) or defaults[key]      # '' is MATLAB's default

    def variables(kind: str, n: int) -> list[Variable]:
        out = []
        extra = sorted(k for k in sections if k.startswith(kind) and not 1 <= int(k[len(kind):]) <= n)
        if extra:
            raise FisFormatError(f"{name}, line {heads[extra[0]]}: section [{extra[0]}] beyond "
                                 f"Num{kind}s={n}")
        for i in range(1, n + 1):
            sec = sections.get(f"{kind}{i}")
            where = f"{name} [{kind}{i}]"
            if sec is None:
                raise FisFormatError(f"{name}: section [{kind}{i}] missing (Num{kind}s={n}); "
                                     "is the file cut short?")
            if "Range" not in sec:
                raise FisFormatError(f"{where}: no Range")
            rtext, rline = sec["Range"]
            rng = _parse_vec(rtext.strip("[]"), f"{where}, line {rline}: Range")
            if len(rng) != 2:
                raise FisFormatError(f"{where}, line {rline}: Range must be [lo hi], got {rtext}")
            nmf = _int(sec.get("NumMFs"), where, "NumMFs")
            mf_keys = sorted((k for k in sec if re.fullmatch(r"MF\d+", k)), key=lambda k: int(k[2:]))
            beyond = [k for k in mf_keys if not 1 <= int(k[2:]) <= nmf]
            if beyond:
                raise FisFormatError(f"{where}, line {sec[beyond[0]][1]}: {beyond[0]} beyond "
                                     f"NumMFs={nmf}")
            mfs = []
            for j in range(1, nmf + 1):
                spec = sec.get(f"MF{j}")
                if spec is None:
                    raise FisFormatError(f"{where}: MF{j} missing (NumMFs={nmf})")
                mm = _MF.match(spec[0])
                at = f"{where}, line {spec[1]}: MF{j}"
                if mm is None:
                    raise FisFormatError(f"{at}: expected 'name':'type',[params], got {spec[0]!r}")
                params = _parse_vec(mm.group(3), at)
                if mm.group(2) == "trimf" and len(params) == 4:
                    params = params[:3]                # MATLAB reads a padded trimf
                try:
                    mfs.append(MF(mm.group(1), mm.group(2), tuple(params)))
                except ValueError as exc:
                    raise FisFormatError(f"{at}: {exc}") from None
            try:
                out.append(Variable(sec.get("Name", (f"{kind}{i}", 0))[0].strip("'\""),
                                    tuple(rng), tuple(mfs)))
            except ValueError as exc:
                raise FisFormatError(f"{where}: {exc}") from None
        return out

    nin = _int(system.get("NumInputs"), f"{name} [System]", "NumInputs", lo=1)
    nout = _int(system.get("NumOutputs"), f"{name} [System]", "NumOutputs", lo=1)
    ins = variables("Input", nin)
    outs = variables("Output", nout)
    nmfs = [len(v.mfs) for v in ins + outs]
    parsed = []
    for lineno, line in rules:
        at = f"{name}, line {lineno}"
        m = _RULE.match(line)
        if m is None:
            raise FisFormatError(f"{at}: rule must look like '1 2, 3 (1) : 1', got {line!r}")
        ant = _indices(m.group(1), at, "antecedent")
        cons = _indices(m.group(2), at, "consequent")
        if len(ant) != nin or len(cons) != nout:
            raise FisFormatError(f"{at}: rule needs {nin} antecedent and {nout} "
                                 f"consequent indices, got {len(ant)} and {len(cons)}")
        for k, (idx, n_mf) in enumerate(zip(ant + cons, nmfs, strict=True)):
            var = (ins + outs)[k].name
            if idx != 0 and n_mf == 0:
                raise FisFormatError(f"{at}: rule {len(parsed) + 1} names set {idx} of "
                                     f"{'input' if k < nin else 'output'} {var!r}, which has "
                                     "no membership functions (NumMFs=0): its index must be 0")
            if abs(idx) > n_mf:
                raise FisFormatError(f"{at}: index {idx} of {var!r} is out of range "
                                     f"(it has {n_mf} membership functions)")
        try:
            weight = float(m.group(3))
        except ValueError:
            raise FisFormatError(f"{at}: rule weight must be a number in [0, 1], "
                                 f"got {m.group(3)!r}") from None
        if not 0.0 <= weight <= 1.0:
            raise FisFormatError(f"{at}: rule weight must be in [0, 1], got {m.group(3)!r}")
        conn = _indices(m.group(4), at, "connection")[0]
        if conn not in (1, 2):
            raise FisFormatError(f"{at}: rule connection must be 1 (AND) or 2 (OR), got {conn}")
        parsed.append(Rule(ant, cons, weight, conn))
    n_rules = _int(system.get("NumRules"), f"{name} [System]", "NumRules")
    if n_rules != len(parsed):
        where = f"{name}, line {system['NumRules'][1]}"
        cut = "" if "Rules" in sections else " and there is no [Rules] section"
        raise FisFormatError(f"{where}: NumRules={n_rules} but the file has {len(parsed)} "
                             f"rule lines{cut}; is the file cut short?")
    try:
        return FIS(sval("Name", "fis"), tuple(ins), tuple(outs), tuple(parsed),
                   and_method=method("AndMethod"), or_method=method("OrMethod"),
                   imp_method=method("ImpMethod"), agg_method=method("AggMethod"),
                   defuzz_method=method("DefuzzMethod"), type=typ, **options)
    except ValueError as exc:
        raise FisFormatError(f"{name}: {exc}") from None


def read_fis(path: str | Path, **options) -> FIS:
    """Read a .fis file (UTF-8); ``options`` are extra :class:`FIS` fields (mode, n_points, ...)."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise FisFormatError(f"{path}: cannot be read ({exc.strerror})") from None
    return loads_fis(decode_text(data, str(path), FisFormatError), str(path), **options)
