"""Generate floodjax's API reference, ``docs/api.md``, from the docstrings.

``python -m floodjax.docs_api`` writes ``docs/api.md`` (``--check`` only compares and exits
with status 1 if the committed file is stale; ``--out FILE`` writes elsewhere). No dependency
beyond the standard library: the names are those of the top-level export table
(``floodjax._EXPORTS``) and of each subpackage's ``__all__``; for each name the page gives
its signature and the first paragraph of its docstring, grouped by module. The output is
deterministic (memory addresses are removed from default values), so that the test suite can
regenerate it in memory and fail when the committed page is stale (``tests/test_docs.py``).
"""

from __future__ import annotations

import argparse
import enum
import importlib
import inspect
import pkgutil
import re
import sys
from pathlib import Path

__all__ = ["api_markdown", "public_names", "main"]

_ADDRESS = re.compile(r" at 0x[0-9a-fA-F]+")
_ROLE = re.compile(r":(?:func|class|meth|data|mod|attr|exc|obj):`(~?)([\w.]+)`")


def _markdown_roles(text: str) -> str:
    """Sphinx cross-reference roles as Markdown code spans (``:func:`~a.b.c``` -> ```c```)."""
    return _ROLE.sub(lambda m: f"`{m.group(2).rsplit('.', 1)[-1] if m.group(1) else m.group(2)}`", text)
_DEFAULT_PATH = Path(__file__).resolve().parents[1] / "docs" / "api.md"


def public_names() -> dict[str, list[tuple[str, object]]]:
    """The public names of floodjax, grouped by module.

    **Returns** ``{module name: [(public dotted name, object), ...]}``: first ``floodjax``
    (the lazy export table, grouped by the module each name is loaded from, e.g.
    ``floodjax (from .continuation)``), then each subpackage of floodjax that declares
    ``__all__``, in alphabetical order.
    """
    import floodjax

    groups: dict[str, list[tuple[str, object]]] = {}
    for name, (mod, attr) in sorted(floodjax._EXPORTS.items(), key=lambda kv: (kv[1][0], kv[0].lower())):
        groups.setdefault(f"floodjax (from floodjax{mod})", []).append((f"floodjax.{name}", getattr(floodjax, name)))
    for info in sorted(pkgutil.iter_modules(floodjax.__path__), key=lambda m: m.name):
        if not info.ispkg or info.name.startswith("_"):
            continue
        module = importlib.import_module(f"floodjax.{info.name}")
        names = getattr(module, "__all__", None)
        if not names:
            continue
        groups[module.__name__] = [(f"{module.__name__}.{n}", getattr(module, n)) for n in sorted(names, key=str.lower)]
    return groups


class _Annotation:
    """A postponed (string) annotation shown as written, without the quotes of its repr."""

    def __init__(self, text: str):
        self.text = text

    def __repr__(self) -> str:
        return self.text


def _unquoted(sig: inspect.Signature) -> inspect.Signature:
    def fix(a):
        return _Annotation(a) if isinstance(a, str) else a

    params = [p.replace(annotation=fix(p.annotation)) for p in sig.parameters.values()]
    return sig.replace(parameters=params, return_annotation=fix(sig.return_annotation))


def _signature(name: str, obj: object) -> str:
    short = name.rsplit(".", 1)[-1]
    if isinstance(obj, type) and issubclass(obj, enum.Enum):
        members = ", ".join(m.name for m in obj)
        return f"enum {short}: {members}"
    if isinstance(obj, type) or callable(obj):
        try:
            sig = str(_unquoted(inspect.signature(obj)))
        except (TypeError, ValueError):
            sig = "(...)"
        kind = "class " if isinstance(obj, type) else ""
        return _ADDRESS.sub("", f"{kind}{short}{sig}")
    return f"{short}: {type(obj).__name__}"


def _first_paragraph(obj: object) -> str:
    if isinstance(obj, str):  # a module's docstring
        doc = obj
    elif not (isinstance(obj, type) or callable(obj)) or isinstance(obj, enum.Enum):
        return ""
    else:
        doc = obj.__doc__ if isinstance(obj, type) else inspect.getdoc(obj)
    if not doc:
        return "*(no docstring)*"
    doc = inspect.cleandoc(doc)
    if isinstance(obj, type) and doc.startswith(f"{obj.__name__}("):
        return "*(no docstring)*"  # the signature dataclasses write when a class has none
    para = doc.split("\n\n", 1)[0].strip()
    return _markdown_roles(_ADDRESS.sub("", " ".join(line.strip() for line in para.splitlines())))


def environment_stamp() -> str:
    """The line of ``docs/api.md`` naming the Python and library versions it was generated
    with: signatures show default values' reprs and Python's formatting, which other
    versions may print differently."""
    import platform
    from importlib.metadata import version

    libs = ", ".join(f"{m} {version(m)}" for m in ("jax", "diffrax", "equinox", "optax", "numpy"))
    return f"Generated with Python {platform.python_version()}, {libs}."


def api_markdown() -> str:
    """The text of ``docs/api.md``: every public name with its signature and the first
    paragraph of its docstring, grouped by module (see :func:`public_names`)."""
    lines = [
        "# API reference",
        "",
        "Generated from the docstrings by `python -m floodjax.docs_api` (do not edit by hand;",
        "`tests/test_docs.py` fails when this page is stale). Each entry gives the signature and",
        "the first paragraph of the docstring; Python's `help()` on the object shows the rest.",
        "",
        environment_stamp(),
        "",
    ]
    groups = public_names()
    lines.append("Modules: " + ", ".join(f"[{g}](#{_anchor(g)})" for g in groups))
    lines.append("")
    for group, entries in groups.items():
        lines += [f"## {group}", ""]
        if not group.startswith("floodjax ("):
            intro = _first_paragraph(importlib.import_module(group).__doc__)
            if intro:
                lines += [intro, ""]
        for dotted, obj in entries:
            lines.append(f"### `{dotted}`")
            lines.append("")
            sig = _signature(dotted, obj).replace("\n", " ")
            lines += ["```python", sig, "```", ""]
            para = _first_paragraph(obj)
            if para:
                lines += [para, ""]
    return "\n".join(lines).rstrip() + "\n"


def _anchor(title: str) -> str:
    text = re.sub(r"[^\w\- ]", "", title.lower())
    return text.replace(" ", "-")


def main(argv=None) -> int:
    """``python -m floodjax.docs_api [--check] [--out FILE]``: write (or check) docs/api.md."""
    parser = argparse.ArgumentParser(prog="python -m floodjax.docs_api", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=_DEFAULT_PATH, help="where to write (default: docs/api.md)")
    parser.add_argument("--check", action="store_true", help="do not write; exit 1 if the file is stale")
    args = parser.parse_args(argv)
    text = api_markdown()
    if args.check:
        current = args.out.read_text(encoding="utf-8") if args.out.exists() else ""
        if current != text:
            print(f"{args.out} is stale: run `python -m floodjax.docs_api`", file=sys.stderr)
            return 1
        print(f"{args.out} is up to date")
        return 0
    from .io import write_text

    write_text(args.out, text)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
