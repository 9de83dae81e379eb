"""The documentation cannot rot: the tutorial's code runs, its shell lines parse, the API
reference is up to date and every dotted name the docs mention exists."""

import functools
import importlib
import os
import re
import shlex
import warnings
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = sorted((ROOT / "docs").glob("*.md"))
PAGES = [ROOT / "README.md", *DOCS]
TUTORIAL = ROOT / "docs" / "tutorial.md"


def _blocks(text, lang):
    return re.findall(rf"^```{lang}\n(.*?)^```", text, re.S | re.M)


def _shell_lines(text):
    """The ``floodjax ...`` command lines of the ```bash blocks (continuations joined)."""
    lines = []
    for block in _blocks(text, "bash"):
        block = block.replace("\\\n", " ")
        for line in block.splitlines():
            line = line.split(" #", 1)[0].strip()
            if line.startswith("floodjax "):
                lines.append(line)
    return lines


def test_tutorial_code_runs(monkeypatch, tmp_path):
    """Every ```python block of docs/tutorial.md, executed in order in one namespace in quick
    mode (FLOODJAX_QUICK=1, which the tutorial's code reads), runs to the end. The blocks
    carry their own checks against the paper and the numbers the page quotes (the static
    heel 20.6° ± 0.2°, the calibrated G¹/H¹ values to the 4 digits the text gives)."""
    monkeypatch.setenv("FLOODJAX_QUICK", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.chdir(tmp_path)
    blocks = _blocks(TUTORIAL.read_text(encoding="utf-8"), "python")
    assert len(blocks) >= 6, "the tutorial lost its code blocks"
    namespace = {"__name__": "__tutorial__"}
    for i, block in enumerate(blocks):
        exec(compile(block, f"{TUTORIAL.name} python block {i + 1}", "exec"), namespace)  # noqa: S102
    bset = namespace["bset"]
    assert len(bset.curves) >= 2, "the Fig. 11b step found no curves"
    assert {c.kind.value for c in bset.curves} >= {"fold", "neimark_sacker"}


def test_tutorial_shell_lines_parse():
    """Every ``floodjax ...`` line of the tutorial is accepted by the command line's parser
    (`build_parser().parse_args`; argparse exits on an unknown option or a bad value)."""
    from floodjax.cli import build_parser

    lines = _shell_lines(TUTORIAL.read_text(encoding="utf-8"))
    assert len(lines) >= 4
    parser = build_parser()
    for line in lines:
        try:
            args = parser.parse_args(shlex.split(line)[1:])
        except SystemExit as e:  # argparse's way of saying no
            pytest.fail(f"docs/tutorial.md: `{line}` is rejected by the parser (exit {e.code})")
        assert args.command is not None, line


@pytest.mark.parametrize("page", [p for p in PAGES if p != TUTORIAL], ids=lambda p: p.name)
def test_other_pages_shell_lines_parse(page):
    """The ``floodjax ...`` lines of README.md and the other docs pages parse too (same check)."""
    from floodjax.cli import build_parser

    parser = build_parser()
    for line in _shell_lines(page.read_text(encoding="utf-8")):
        if line.split()[1] in ("--help", "--version"):
            continue
        try:
            parser.parse_args(shlex.split(line)[1:])
        except SystemExit as e:
            pytest.fail(f"{page.name}: `{line}` is rejected by the parser (exit {e.code})")


def test_api_reference_is_up_to_date():
    """docs/api.md is what `python -m floodjax.docs_api` generates now (regenerated in memory).
    Compared only where Python and the libraries are the versions the page names (their
    reprs of default values and signature formatting can differ): elsewhere skipped, saying
    so."""
    from floodjax.docs_api import api_markdown, environment_stamp

    current = (ROOT / "docs" / "api.md").read_text(encoding="utf-8")
    if environment_stamp() not in current:
        pytest.skip(f"docs/api.md was generated in another environment (this one: {environment_stamp()})")
    assert current == api_markdown(), "docs/api.md is stale: run `python -m floodjax.docs_api`"


def test_api_reference_covers_every_export():
    """Every name of floodjax's export table and of each subpackage's ``__all__`` has an entry."""
    import floodjax
    from floodjax.docs_api import public_names

    text = (ROOT / "docs" / "api.md").read_text(encoding="utf-8")
    for name in floodjax._EXPORTS:
        assert f"### `floodjax.{name}`" in text, name
    n = sum(len(v) for v in public_names().values())
    assert text.count("\n### `") == n


_DOTTED = re.compile(r"(?<![\w./-])(floodjax|fj)((?:\.[A-Za-z_]\w*)+)")


def _resolve(dotted):
    """Import the longest module prefix of `dotted` and getattr the rest; raise if it fails."""
    parts = dotted.split(".")
    obj, i = None, len(parts)
    while i > 0:
        try:
            obj = importlib.import_module(".".join(parts[:i]))
            break
        except ModuleNotFoundError:
            i -= 1
    if obj is None:
        raise ImportError(dotted)
    with warnings.catch_warnings():  # a page may name a deprecated alias on purpose
        warnings.simplefilter("ignore", DeprecationWarning)
        for attr in parts[i:]:
            obj = getattr(obj, attr)
    return obj


@functools.lru_cache(maxsize=None)
def _format_ids():
    """File-format identifiers (``"format": "floodjax.rbf_network"``): string literals of
    floodjax's source that look like dotted names but name a file format, not an object."""
    ids = set()
    for path in (ROOT / "floodjax").rglob("*.py"):
        ids.update(re.findall(r"[\"'](floodjax\.[\w.]+)[\"']", path.read_text(encoding="utf-8")))
    return ids


def _references(text):
    formats = _format_ids()
    refs = set()
    for m in _DOTTED.finditer(text):
        tail = m.group(2)
        if text[m.end():m.end() + 1] in ("/",) or re.match(r"\.(py|md|toml|json|npz|csv|html)$", tail):
            continue  # a file name, not a Python name
        if "floodjax" + tail not in formats:
            refs.add("floodjax" + tail)
    # ``from floodjax.X import a, b`` in the code blocks
    for m in re.finditer(r"^\s*from (floodjax(?:\.\w+)*) import \(?([\w ,]+)\)?", text, re.M):
        refs.update(f"{m.group(1)}.{n.strip().split(' as ')[0]}" for n in m.group(2).split(",") if n.strip())
    return refs


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_dotted_names_resolve(page):
    """Every ``floodjax.X.Y`` and ``fj.X`` the page mentions can be imported (module prefix)
    and looked up (the rest, by getattr): a renamed or removed name breaks this test, not
    the reader's session."""
    broken = []
    for ref in sorted(_references(page.read_text(encoding="utf-8"))):
        try:
            _resolve(ref)
        except (ImportError, AttributeError) as e:
            broken.append(f"{ref} ({type(e).__name__}: {e})")
    assert not broken, f"{page.name} mentions names that do not exist: " + "; ".join(broken)


def test_docs_api_check_command(tmp_path):
    """`python -m floodjax.docs_api --check --out FILE` exits 1 on a stale file, 0 after writing it."""
    from floodjax.docs_api import main

    out = tmp_path / "api.md"
    out.write_text("stale\n", encoding="utf-8")
    assert main(["--check", "--out", str(out)]) == 1
    assert main(["--out", str(out)]) == 0
    assert main(["--check", "--out", str(out)]) == 0
    assert os.path.getsize(out) > 1000


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_relative_links_exist(page):
    """Every relative Markdown link ``[text](path)`` of the page points at a file or folder
    of the repository (web links and in-page anchors are not checked)."""
    text = page.read_text(encoding="utf-8")
    missing = []
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if re.match(r"[a-z]+:", target) or target.startswith("#"):
            continue
        if not (page.parent / target.split("#", 1)[0]).exists():
            missing.append(target)
    assert not missing, f"{page.name} links to missing files: {missing}"


def test_source_docstrings_name_existing_objects():
    """The dotted ``floodjax.X.Y`` names in floodjax's own source (docstrings, comments,
    messages) and in examples/ resolve as well: the API reference is built from them."""
    broken = []
    files = [*sorted((ROOT / "floodjax").rglob("*.py")), *sorted((ROOT / "examples").glob("*.py"))]
    for path in files:
        for ref in sorted(_references(path.read_text(encoding="utf-8"))):
            try:
                _resolve(ref)
            except (ImportError, AttributeError) as e:
                broken.append(f"{path.relative_to(ROOT)}: {ref} ({type(e).__name__})")
    assert not broken, "names that do not exist: " + "; ".join(broken)
