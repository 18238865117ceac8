"""One renderer for every report: a list of blocks as Markdown and as an HTML page.

The HTML page carries its CSS inline and needs nothing from outside its folder: figures
are embedded (``embed=True``, the paper's report) or referenced as files relative to
the page (``embed=False``, the comparison report).  In text, backquotes (code) and
double asterisks (bold) are the only markup, rendered alike in both formats.
"""

from __future__ import annotations

import base64
import html
import math
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Block", "fmt", "md_table", "render_html", "render_markdown"]


@dataclass
class Block:
    """One piece of a report.  ``kind``: ``h1``, ``h2``, ``h3``, ``p``, ``list``,
    ``table`` (content ``(head, rows)``) or ``img`` (content a path relative to the
    report, ``extra`` the caption)."""

    kind: str
    content: object
    extra: object = None


def fmt(v, digits=4) -> str:
    """A number in ``digits`` significant digits; ``None`` as an em dash."""
    if v is None:
        return "—"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf"
        return f"{v:.{digits}g}"
    return str(v)


def md_table(head, body) -> str:
    """A Markdown table (``|`` in cells escaped)."""
    esc = [[str(c).replace("|", "\\|") for c in row] for row in [head] + body]
    lines = ["| " + " | ".join(esc[0]) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in esc[1:]]
    return "\n".join(lines)


def render_markdown(blocks: list[Block]) -> str:
    out = []
    for b in blocks:
        if b.kind in ("h1", "h2", "h3"):
            out.append("#" * int(b.kind[1]) + f" {b.content}")
        elif b.kind == "p":
            out.append(str(b.content))
        elif b.kind == "list":
            out.append("\n".join(f"- {x}" for x in b.content))
        elif b.kind == "table":
            out.append(md_table(*b.content))
        elif b.kind == "img":
            out.append(f"![{b.extra}]({b.content})\n\n*{b.extra}*")
    return "\n\n".join(out) + "\n"


def _inline_md(s: str) -> str:
    s = html.escape(s)
    parts = s.split("`")
    s = "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(parts))
    parts = s.split("**")
    return "".join(f"<strong>{p}</strong>" if i % 2 else p for i, p in enumerate(parts))


CSS = """body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;max-width:1100px;
margin:2em auto;padding:0 1em;color:#222;line-height:1.45}
h1{font-size:1.6em}h2{margin-top:2em;border-bottom:1px solid #ddd;padding-bottom:.2em}
h3{margin-top:1.5em}
table{border-collapse:collapse;font-size:.86em;margin:1em 0;display:block;overflow-x:auto}
th,td{border:1px solid #ccc;padding:.3em .5em;vertical-align:top}th{background:#f4f4f4}
tr:nth-child(even) td{background:#fafafa}figure{margin:1.5em 0}img{max-width:100%}
figcaption{font-size:.9em;color:#555}code{background:#f2f2f2;padding:0 .2em}
.holds{color:#1a7f37;font-weight:600}.fails{color:#b42318;font-weight:600}"""


def _figure(b: Block, base: Path, embed: bool) -> str | None:
    p = base / b.content
    if not p.exists():
        return None
    if embed:
        src = "data:image/png;base64," + base64.b64encode(p.read_bytes()).decode()
    else:
        src = html.escape(Path(b.content).as_posix(), quote=True)
    cap = html.escape(str(b.extra))
    return (f'<figure><img alt="{html.escape(str(b.extra), quote=True)}" src="{src}">'
            f"<figcaption>{cap}</figcaption></figure>")


def render_html(blocks: list[Block], base: Path, *, title: str = "armbench: paper reproduction",
                embed: bool = True) -> str:
    """The page; ``base`` is the folder the ``img`` paths are relative to (a figure not
    there is left out)."""
    body = []
    for b in blocks:
        if b.kind in ("h1", "h2", "h3"):
            body.append(f"<{b.kind}>{_inline_md(b.content)}</{b.kind}>")
        elif b.kind == "p":
            body.append(f"<p>{_inline_md(str(b.content))}</p>")
        elif b.kind == "list":
            body.append("<ul>" + "".join(f"<li>{_inline_md(x)}</li>" for x in b.content) + "</ul>")
        elif b.kind == "table":
            head, rows = b.content
            th = "".join(f"<th>{_inline_md(str(h))}</th>" for h in head)
            trs = []
            for r in rows:
                tds = []
                for c in r:
                    cls = ' class="holds"' if c == "holds" else (
                        ' class="fails"' if c == "does not hold" else "")
                    tds.append(f"<td{cls}>{_inline_md(str(c))}</td>")
                trs.append("<tr>" + "".join(tds) + "</tr>")
            body.append(f"<table><thead><tr>{th}</tr></thead><tbody>{''.join(trs)}</tbody></table>")
        elif b.kind == "img":
            fig = _figure(b, base, embed)
            if fig is not None:
                body.append(fig)
    return ("<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{html.escape(title)}</title>"
            f"<style>{CSS}</style></head><body>{''.join(body)}</body></html>\n")
