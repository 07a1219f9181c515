"""The documentation builds with warnings as errors, and its code examples run.

* ``sphinx-build -W --keep-going -b html docs <tmp>`` in a subprocess (a fresh interpreter: the
  build imports every public module and must not see this test session's state). The notebooks
  are rendered without execution (``nb_execution_mode = "off"`` in ``docs/conf.py``): the test
  command already executes them with nbmake.
* The ``Examples`` sections of every public module that has some (:data:`DOCTEST_MODULES`;
  ``adrc_design.symbolic`` and ``adrc_design.runtime`` must) run as doctests with the standard
  library's :mod:`doctest`, in this process. That is far cheaper than Sphinx's
  doctest builder, which would parse and resolve the whole site a second time to run the same
  examples.
"""

from __future__ import annotations

import doctest
import importlib
import importlib.util
import os
import pkgutil
import re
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
    for page in ("index.html", "guide.html", "conventions.html", "notebooks.html",
                 "api/index.html", "api/generated/adrc_design.symbolic.html",
                 "api/generated/adrc_design.runtime.html"):
        assert (html / page).is_file(), page
    notebooks = sorted(p.stem for p in (ROOT / "notebooks").glob("*.ipynb"))
    assert notebooks, "no notebooks found"
    for stem in notebooks:
        assert (html / "notebooks" / f"{stem}.html").is_file(), stem
    # the hand-written pages link every API name they cite (Sphinx renders an unresolved
    # reference as bare code without a link, and does not warn outside nitpicky mode)
    for page in ("guide.html", "conventions.html"):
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
