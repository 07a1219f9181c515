"""The documentation builds with warnings as errors, and what it shows is what the code does.

* ``sphinx-build -W --keep-going -b html docs <tmp>`` in a subprocess (a fresh interpreter: the
  build imports every public module and must not see this test session's state). The notebooks
  are rendered without execution (``nb_execution_mode = "off"`` in ``docs/conf.py``): the test
  command already executes them with nbmake.
* The ``Examples`` sections of every public module that has some (:data:`DOCTEST_MODULES`;
  ``adrc_design.symbolic`` and ``adrc_design.runtime`` must) run as doctests with the standard
  library's :mod:`doctest`, in this process. That is far cheaper than Sphinx's
  doctest builder, which would parse and resolve the whole site a second time to run the same
  examples.
* The hand-written pages (:data:`PAGES`): every verb of ``adrc-design`` has its section in the
  guide; every ``$ adrc-design ...`` command shown parses; the transcripts of the quick verbs
  (:data:`TRANSCRIPT_VERBS`) print the output shown, and every refusal shown (one line
  ``adrc-design VERB: error: ...``, no ``--out``) is printed as shown with exit 1 or 2; the ``python`` blocks and ``pycon``
  sessions run (in a subprocess, one namespace per page, in page order; a block after a line
  ``% not run: <why>`` is only compiled); the pages name no file outside the repository and
  speak of the product only.
"""

from __future__ import annotations

import doctest
import importlib
import importlib.util
import os
import contextlib
import io
import json
import pkgutil
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"

#: modules that must have docstring examples (every public module that has some is run)
REQUIRED_EXAMPLES = ("adrc_design.symbolic", "adrc_design.runtime")


def _modules_with_examples() -> list[str]:
    """Public modules of the three packages whose source contains a doctest prompt."""
    found = []
    for package in ("adrc_design", "analysis", "sim"):
        pkg = importlib.import_module(package)
        names = [package] + [i.name for i in pkgutil.walk_packages(pkg.__path__, package + ".")]
        for name in names:
            if any(part.startswith("_") for part in name.split(".")):
                continue
            spec = importlib.util.find_spec(name)
            if spec and spec.origin and spec.origin.endswith(".py") and \
                    ">>> " in Path(spec.origin).read_text(encoding="utf-8"):
                found.append(name)
    return sorted(set(found) | set(REQUIRED_EXAMPLES))


DOCTEST_MODULES = _modules_with_examples()

_HAVE_SPHINX = all(importlib.util.find_spec(m) is not None for m in ("sphinx", "numpydoc", "myst_nb"))


@pytest.mark.skipif(not _HAVE_SPHINX, reason="sphinx, numpydoc and myst-nb are not installed "
                    "(pip install '.[docs]' or '.[test]')")
def test_sphinx_build_has_no_warnings(tmp_path):
    env = {**os.environ, "MPLBACKEND": "Agg", "ADRC_DOCS_NB_EXECUTE": "off"}
    cmd = [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-b", "html",
           "-d", str(tmp_path / "doctrees"), str(DOCS), str(tmp_path / "html")]
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600,
                          check=False)
    assert proc.returncode == 0, (
        f"sphinx-build failed (exit {proc.returncode}):\n{proc.stderr[-6000:]}")
    html = tmp_path / "html"
    # every page the toctree promises exists, and the API reference reached the core
    for page in ("index.html", "guide.html", "your_stage.html", "configuration.html",
                 "conventions.html", "developing.html", "notebooks.html", "api/index.html",
                 "api/generated/adrc_design.symbolic.html",
                 "api/generated/adrc_design.runtime.html",
                 "api/generated/adrc_design.case.html", "api/generated/sim.models.html",
                 "api/generated/adrc_design.cli.html"):
        assert (html / page).is_file(), page
    notebooks = sorted(p.stem for p in (ROOT / "notebooks").glob("*.ipynb"))
    assert notebooks, "no notebooks found"
    for stem in notebooks:
        assert (html / "notebooks" / f"{stem}.html").is_file(), stem
    # the hand-written pages link every API name they cite (Sphinx renders an unresolved
    # reference as bare code without a link, and does not warn outside nitpicky mode)
    for page in ("guide.html", "conventions.html", "developing.html"):
        text = (html / page).read_text(encoding="utf-8")
        refs = re.findall(r'(<a [^>]*>)?<code class="xref py', text)
        assert refs, f"{page} cites no API name"
        unlinked = sum(1 for anchor in refs if not anchor)
        assert unlinked == 0, f"{page}: {unlinked} of {len(refs)} Python references do not resolve"
    # the numpydoc sections of the runtime controller, examples included, made it into its page
    runtime_page = (html / "api/generated/adrc_design.runtime.html").read_text(encoding="utf-8")
    for section in ("Parameters", "Raises", "Examples"):
        assert f">{section}<" in runtime_page, section


@pytest.mark.parametrize("modname", DOCTEST_MODULES)
def test_docstring_examples(modname):
    module = importlib.import_module(modname)
    finder = doctest.DocTestFinder(exclude_empty=True)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    tests = [t for t in finder.find(module, modname) if t.examples]
    assert tests, f"{modname} has no docstring examples"
    for t in tests:
        runner.run(t)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed in {modname}"


# ---------------------------------------------------------------------------------------------
#: the hand-written pages whose commands, code and words are checked (the stage's README is
#: included in the site by ``docs/your_stage.md``)
PAGES = ("docs/guide.md", "docs/developing.md", "docs/configuration.md", "docs/your_stage.md",
         "docs/conventions.md", "docs/index.rst", "docs/notebooks.rst", "docs/api/index.rst",
         "examples/your-stage/README.md")
#: verbs quick enough for their transcripts to run here (a few seconds together); the others'
#: commands are parsed only
TRANSCRIPT_VERBS = ("gains", "margins", "identify", "design")

_FENCE = re.compile(r"^```(\S*)\s*$")


def _blocks(page: str) -> list[tuple[str, str, int, bool]]:
    """``(language, text, first line, run)`` of every fenced block of a page; ``run`` is False
    after a line ``% not run: ...``."""
    lines = (ROOT / page).read_text(encoding="utf-8").splitlines()
    out, i = [], 0
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if not m or not m.group(1):
            i += 1
            continue
        before = next((ln for ln in reversed(lines[:i]) if ln.strip()), "")
        j = i + 1
        while j < len(lines) and not lines[j].startswith("```"):
            j += 1
        out.append((m.group(1), "\n".join(lines[i + 1:j]) + "\n", i + 2,
                    not before.startswith("% not run")))
        i = j + 1
    return out


def _transcripts(page: str) -> list[tuple[list[str], list[str], int]]:
    """``(argv, output lines shown, line)`` of every ``$ adrc-design ...`` of a page's blocks."""
    found = []
    for lang, text, line, _ in _blocks(page):
        if lang not in ("console", "text", "sh", "bash"):
            continue
        rows = text.splitlines()
        for k, row in enumerate(rows):
            if not row.startswith("$ adrc-design"):
                continue
            argv = shlex.split(row[2:], comments=True)[1:]
            shown = []
            for nxt in rows[k + 1:]:
                if nxt.startswith("$ "):
                    break
                shown.append(nxt.rstrip())
            found.append((argv, shown, line + k))
    return found


def _cli_verbs() -> list[str]:
    from adrc_design.cli import _COMMANDS

    return list(_COMMANDS)


def test_the_guide_has_a_section_for_every_verb():
    text = (DOCS / "guide.md").read_text(encoding="utf-8")
    sections = re.findall(r"^## `adrc-design (\S+)`$", text, flags=re.MULTILINE)
    assert sorted(sections) == sorted(_cli_verbs()), (
        "docs/guide.md needs one section '## `adrc-design VERB`' per verb of the command line")
    shown = {argv[0] for argv, _, _ in _transcripts("docs/guide.md") if argv}
    assert set(_cli_verbs()) <= shown, f"verbs without an example: {set(_cli_verbs()) - shown}"


@pytest.mark.parametrize("page", PAGES)
def test_commands_shown_parse(page):
    from adrc_design.cli import build_parser

    parser = build_parser()
    for argv, _, line in _transcripts(page):
        err = io.StringIO()
        try:
            with contextlib.redirect_stderr(err):
                parser.parse_args(argv)
        except SystemExit as exc:
            pytest.fail(f"{page}:{line}: 'adrc-design {' '.join(argv)}' does not parse "
                        f"(exit {exc.code}): {err.getvalue().strip()}")


def _in_order(shown: list[str], printed: list[str]) -> str | None:
    """None when every shown line is printed, in order (``...`` skips lines), else the first
    line that is not."""
    pos = 0
    for want in shown:
        if want == "...":
            continue
        try:
            pos = printed.index(want, pos) + 1
        except ValueError:
            return want
    return None


def _is_refusal(argv: list[str], shown: list[str]) -> bool:
    """A transcript that shows only the verb's one-line error (``adrc-design VERB: error: ...``)."""
    lines = [s for s in shown if s and s != "..."]
    return bool(lines) and all(s.startswith(f"adrc-design {argv[0]}: error: ") for s in lines)


@pytest.mark.parametrize("page", ["docs/guide.md", "examples/your-stage/README.md"])
def test_transcripts_print_what_they_show(page, monkeypatch):
    """The quick verbs' transcripts print their output (exit 0); a refusal shown for any verb
    without ``--out`` (refused before any work) exits 1 or 2 with that line on stderr."""
    from adrc_design.cli import main

    monkeypatch.chdir(ROOT)  # the commands run from the repository's top folder
    ran = refused = 0
    for argv, shown, line in _transcripts(page):
        if not argv or not any(s and s != "..." for s in shown):
            continue
        refusal = _is_refusal(argv, shown)
        if refusal and "--out" in argv:
            continue  # a folder the transcript's reader made; the output-folder tests own that
        if not refusal and argv[0] not in TRANSCRIPT_VERBS:
            continue
        assert "--out" not in argv, f"{page}:{line}: a transcript run here writes nothing"
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            status = main(argv)
        stream = err if refusal else out
        if refusal:
            assert status in (1, 2), f"{page}:{line}: exit {status}, not a refusal: {out.getvalue()}"
            refused += 1
        else:
            assert status == 0, f"{page}:{line}: exit {status}: {err.getvalue().strip()}"
            ran += 1
        missing = _in_order(shown, [ln.rstrip() for ln in stream.getvalue().splitlines()])
        assert missing is None, (f"{page}:{line}: 'adrc-design {' '.join(argv)}' no longer "
                                 f"prints\n  {missing}\nIt prints:\n{stream.getvalue()}")
    assert ran, f"{page} shows no transcript of {TRANSCRIPT_VERBS}"
    if page == "docs/guide.md":
        assert refused >= 5, f"{page}: only {refused} refusals checked"


_RUNNER = r"""
import doctest, json, sys
pages = json.loads(open(sys.argv[1], encoding="utf-8").read())
failed = 0
for page, blocks in pages.items():
    ns = {"__name__": "__docs__"}
    for lang, code, line in blocks:
        if lang == "python":
            exec(compile("\n" * (line - 1) + code, page, "exec"), ns)
            continue
        test = doctest.DocTestParser().get_doctest(code, ns, f"{page}:{line}", page, line - 1)
        runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
        runner.run(test, clear_globs=False)
        failed += runner.failures
sys.exit(1 if failed else 0)
"""


def test_code_blocks_run(tmp_path):
    pages = {}
    for page in ("docs/guide.md", "docs/developing.md"):
        blocks = []
        for lang, code, line, run in _blocks(page):
            if lang == "python":
                compile(code, f"{page}:{line}", "exec")  # every block at least compiles
            if run and lang in ("python", "pycon"):
                blocks.append((lang, code, line))
        assert any(lang == "pycon" for lang, _, _ in blocks), f"{page} checks no result"
        pages[page] = blocks
    spec = tmp_path / "blocks.json"
    spec.write_text(json.dumps(pages), encoding="utf-8")
    env = {**os.environ, "MPLBACKEND": "Agg",
           "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    work = tmp_path / "work"  # files the examples write land here
    work.mkdir()
    proc = subprocess.run([sys.executable, "-c", _RUNNER, str(spec)], cwd=work, env=env,
                          capture_output=True, text=True, timeout=600, check=False)
    assert proc.returncode == 0, f"{proc.stdout[-6000:]}\n{proc.stderr[-6000:]}"


#: words and names the pages must not contain: the product speaks of itself only
_FOREIGN = re.compile(r"\bissues?\b|design notes|/work/|/tmp/|/home/|~/|\bhelpers?\b",
                      re.IGNORECASE)


@pytest.mark.parametrize("page", PAGES)
def test_pages_speak_of_the_product_only(page):
    for n, row in enumerate((ROOT / page).read_text(encoding="utf-8").splitlines(), 1):
        hit = _FOREIGN.search(row)
        assert hit is None, f"{page}:{n}: {hit.group(0)!r} in: {row.strip()}"
