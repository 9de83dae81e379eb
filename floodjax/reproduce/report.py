"""The report of a reproduction: ``index.md`` and a self-contained ``index.html`` (inline
style, figures as relative links), one section per figure."""

from __future__ import annotations

import html
from collections import Counter
from pathlib import Path
from typing import Sequence

from .job import Verdict

PAPER = ("Murashige, S., Yamada, T. & Aihara, K. 2000 Nonlinear analyses of roll motion of a flooded ship in "
         "waves. Phil. Trans. R. Soc. Lond. A 358, 1793–1812.")


def verdict_counts(records) -> dict:
    """``{verdict value: count}`` over every comparison of `records`."""
    c = Counter(row["verdict"] for r in records for row in r.get("comparisons", ()))
    return {v.value: c.get(v.value, 0) for v in Verdict}


def _num(v) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (list, tuple)):
        return "–".join(_num(x) for x in v)
    if isinstance(v, float):
        return f"{v:.4g}" if v != 0 else "0"
    return str(v)


def _diff(row) -> str:
    d = row.get("difference")
    if d is None:
        return "–"
    return f"{d:+.3g}"


def _tol(row) -> str:
    t = row.get("tolerance")
    return "–" if t is None else f"±{t:.3g}"


def _param_rows(rec) -> tuple[list[str], list[list[str]]]:
    """One row per parameter, one column per parameter set: value (source)."""
    sets = rec.get("parameters", {})
    names = []
    for s in sets.values():
        for n in s:
            if n not in names:
                names.append(n)
    rows = []
    for n in names:
        cells = []
        units = ""
        for s in sets.values():
            e = s.get(n)
            if e is None:
                cells.append("–")
                continue
            units = e.get("units", "") or units
            cells.append(f"{_num(e['value'])} ({e['source']})")
        rows.append([n, units] + cells)
    return list(sets), rows


def _header(preset, quick, records, wall_s) -> list[str]:
    counts = verdict_counts(records)
    from .. import __version__

    lines = [
        f"Reproduction of {PAPER}",
        "",
        f"floodjax {__version__}; flooded-ship preset **{preset}**; {'quick (smoke) sizes' if quick else 'full sizes'}; "
        f"this run {wall_s:.0f} s.",
        "",
        "Figs 1–7 analyse floodjax's SYNTHETIC stand-in for the unpublished tank record (the flooded ship with its "
        "provisional coefficients at Ω = 3.5, A0 = 1.0, A1 = 0.7): their paper values are of the tank data, shown "
        "beside floodjax's without a verdict. Which coefficients come from the paper, which are derived, calibrated "
        "or chosen, and what that means for each figure: docs/coefficients.md.",
        "",
        "Verdicts: " + ", ".join(f"{k}: {v}" for k, v in counts.items() if v),
    ]
    return lines


def write_report(out: Path, records: Sequence[dict], *, preset: str, quick: bool, wall_s: float):
    """Write ``out/index.md`` and ``out/index.html``. **Returns** their paths."""
    from ..io import atomic_write_bytes

    out = Path(out)
    md = _markdown(records, preset, quick, wall_s)
    page = _html(records, preset, quick, wall_s)
    return (atomic_write_bytes(out / "index.md", md.encode("utf-8")),
            atomic_write_bytes(out / "index.html", page.encode("utf-8")))


def _overview(records):
    rows = []
    for r in records:
        cs = r.get("comparisons", [])
        agree = sum(c["verdict"] in (Verdict.AGREES.value, Verdict.QUALITATIVE_YES.value) for c in cs)
        tested = sum(c["verdict"] not in (Verdict.SYNTHETIC.value, Verdict.INFO.value) for c in cs)
        rows.append([r["id"], r["title"] + (" (SYNTHETIC data)" if r.get("synthetic") else ""), r["status"],
                     f"{r.get('wall_s', 0):.1f} s" + ("" if r.get("ran") else " (reused)"),
                     f"{agree} of {tested}" if tested else "–"])
    return ["figure", "title", "status", "wall time", "agree"], rows


def _md_table(head, rows) -> list[str]:
    esc = [[str(c).replace("|", "\\|").replace("\n", " ") for c in r] for r in rows]
    return ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)] + ["| " + " | ".join(r) + " |" for r in esc]


_CMP_HEAD = ["quantity", "paper", "floodjax", "units", "difference", "tolerance", "verdict", "note"]


def _cmp_rows(rec):
    return [[c["quantity"], _num(c["paper"]), _num(c["floodjax"]), c["units"], _diff(c), _tol(c), c["verdict"],
             c["note"]] for c in rec.get("comparisons", [])]


def _markdown(records, preset, quick, wall_s) -> str:
    lines = ["# floodjax reproduce", ""] + _header(preset, quick, records, wall_s) + [""]
    head, rows = _overview(records)
    lines += _md_table(head, rows) + [""]
    for r in records:
        lines += [f"## {r['title']}" + (" — SYNTHETIC data" if r.get("synthetic") else ""), ""]
        lines += [f"*The paper's figure:* {r['caption']}", ""]
        if r["status"] == "ok":
            lines += [f"![{r['id']}]({r['id']}/{r['files']['figure']})", ""]
        else:
            lines += [f"**FAILED:** `{r.get('error', '')}`", ""]
        lines += [f"Wall time {r.get('wall_s', 0):.1f} s ({'computed in this run' if r.get('ran') else 'reused: inputs unchanged'}); "
                  f"input hash `{r['input_hash'][:12]}`; data: `{r['id']}/data.npz`.", ""]
        if r.get("comparisons"):
            lines += _md_table(_CMP_HEAD, _cmp_rows(r)) + [""]
        for n in r.get("notes", []):
            lines += [f"- {n}"]
        if r.get("notes"):
            lines.append("")
        sets, prow = _param_rows(r)
        if prow:
            lines += ["<details><summary>parameters and coefficient sources</summary>", ""]
            lines += _md_table(["parameter", "units"] + sets, prow) + ["", "</details>", ""]
    return "\n".join(lines) + "\n"


_CSS = """body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:.5em 0;font-size:.9em}td,th{border:1px solid #ccc;padding:.25em .5em;vertical-align:top}
th{background:#f3f3f3}img{max-width:100%;border:1px solid #ddd}.synthetic{color:#a60}
.agrees{background:#e6f4e6}.differs{background:#fbe3e3}.missing{background:#fff4d6}code{font-size:.9em}"""


def _verdict_class(v: str) -> str:
    if v.startswith("agrees"):
        return "agrees"
    if v.startswith("differs"):
        return "differs"
    return "missing" if v == Verdict.MISSING.value else ""


def _html_table(head, rows, classes=None) -> str:
    e = html.escape
    out = ["<table><tr>" + "".join(f"<th>{e(h)}</th>" for h in head) + "</tr>"]
    for i, r in enumerate(rows):
        cls = f' class="{classes[i]}"' if classes and classes[i] else ""
        out.append(f"<tr{cls}>" + "".join(f"<td>{e(str(c))}</td>" for c in r) + "</tr>")
    return "\n".join(out + ["</table>"])


def _html(records, preset, quick, wall_s) -> str:
    e = html.escape
    parts = ["<!DOCTYPE html><html><head><meta charset='utf-8'><title>floodjax reproduce</title>",
             f"<style>{_CSS}</style></head><body><h1>floodjax reproduce</h1>"]
    for line in _header(preset, quick, records, wall_s):
        if line:
            parts.append("<p>" + e(line).replace("**", "") + "</p>")
    head, rows = _overview(records)
    parts.append(_html_table(head, [[f"{r[0]}"] + r[1:] for r in rows]))
    for r in records:
        syn = " <span class='synthetic'>— SYNTHETIC data</span>" if r.get("synthetic") else ""
        parts.append(f"<h2 id='{e(r['id'])}'>{e(r['title'])}{syn}</h2>")
        parts.append(f"<p><em>The paper's figure:</em> {e(r['caption'])}</p>")
        if r["status"] == "ok":
            src = f"{r['id']}/{r['files']['figure']}"
            parts.append(f"<p><a href='{e(src)}'><img src='{e(src)}' alt='{e(r['id'])}'></a></p>")
        else:
            parts.append(f"<p class='differs'><strong>FAILED:</strong> <code>{e(r.get('error', ''))}</code></p>")
        parts.append(f"<p>Wall time {r.get('wall_s', 0):.1f} s "
                     f"({'computed in this run' if r.get('ran') else 'reused: inputs unchanged'}); input hash "
                     f"<code>{e(r['input_hash'][:12])}</code>; data: <a href='{e(r['id'])}/data.npz'>data.npz</a>.</p>")
        if r.get("comparisons"):
            parts.append(_html_table(_CMP_HEAD, _cmp_rows(r), [_verdict_class(c["verdict"]) for c in r["comparisons"]]))
        if r.get("notes"):
            parts.append("<ul>" + "".join(f"<li>{e(n)}</li>" for n in r["notes"]) + "</ul>")
        sets, prow = _param_rows(r)
        if prow:
            parts.append("<details><summary>parameters and coefficient sources</summary>")
            parts.append(_html_table(["parameter", "units"] + sets, prow) + "</details>")
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"
