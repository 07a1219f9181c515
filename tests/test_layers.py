"""The package layering, read from every module's imports with ``ast``.

Layers (``adrc_design``'s package docstring): the leaves ``sim`` (time domain) and ``analysis``
(frequency domain) import neither each other nor ``adrc_design``; the core (symbolic, design,
runtime, errors, validation, generic baseline rules, the Case) imports neither the studies, the
paper case nor the application (config, report, cli), and ``sim``/``analysis`` only inside
functions so that ``import adrc_design`` stays light; the generic studies
(``adrc_design.studies``: tuning, robustness, population, figures) import neither the paper case
nor the application; the paper case does not import the application; so only the application
imports the paper; nothing imports the command line. Cross-package imports stand at module top (a module's header shows what
it depends on), except casadi, matplotlib and the numba-compiled kernels, and except in the
command line, whose verbs import their implementation when they run so that ``--help`` is fast.

The checker is a plain function so that a test can plant a forbidden import in a copy of the tree
and see it fail.
"""

from __future__ import annotations

import ast
import functools
import shutil
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("adrc_design", "analysis", "sim")
#: modules a function may import lazily although they belong to the project (compiled kernels)
LAZY_OK = ("sim.hysteresis._kernels", "sim._closed_loop_kernels")


@dataclass(frozen=True)
class Edge:
    """One import: ``source`` imports ``target`` (``lazy`` when inside a function)."""

    source: str
    target: str
    lazy: bool
    line: int


def _module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _resolve(module: str, is_pkg: bool, node: ast.ImportFrom) -> list[str]:
    if node.level:
        base = module.split(".")
        base = base if is_pkg else base[:-1]
        base = base[: len(base) - (node.level - 1)]
        prefix = ".".join(base)
        mod = f"{prefix}.{node.module}" if node.module else prefix
    else:
        mod = node.module or ""
    # "from pkg import sub" may name a submodule: record both, the checker uses the longest
    return [mod] + [f"{mod}.{a.name}" for a in node.names]


def import_edges(root: Path) -> list[Edge]:
    """Every import between project modules under ``root``."""
    edges = []
    for pkg in PACKAGES:
        for path in sorted((root / pkg).rglob("*.py")):
            edges += _file_edges(_module_name(path, root), path.name == "__init__.py",
                                 path.read_text(encoding="utf-8"))
    return edges


@functools.lru_cache(maxsize=None)
def _file_edges(module: str, is_pkg: bool, source: str) -> tuple[Edge, ...]:
    """The imports of one module's source (cached: the planted-import tests re-read a copy of
    the tree in which one file differs, and parse only that one again)."""
    tree = ast.parse(source, filename=module)
    lazy_nodes, typing_nodes = set(), set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            lazy_nodes.update(id(n) for n in ast.walk(node) if n is not node)
        elif (isinstance(node, ast.If) and isinstance(node.test, ast.Name)
              and node.test.id == "TYPE_CHECKING"):
            typing_nodes.update(id(n) for n in ast.walk(node))
    edges = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            targets = _resolve(module, is_pkg, node)
        else:
            continue
        if id(node) in typing_nodes:
            continue
        for t in targets:
            if t.split(".")[0] in PACKAGES:
                edges.append(Edge(module, t, id(node) in lazy_nodes, node.lineno))
    return tuple(edges)


def layer(module: str) -> str:
    """``sim``, ``analysis``, ``core``, ``studies``, ``paper``, ``application`` or ``cli``."""
    top = module.split(".")[0]
    if top in ("sim", "analysis"):
        return top
    parts = module.split(".")
    sub = parts[1] if len(parts) > 1 else ""
    if sub in ("paper", "studies"):
        return sub
    if sub == "cli":
        return "cli"
    if sub in ("config", "report"):
        return "application"
    return "core"


#: (source layer, target layer) pairs never allowed, lazily or not
FORBIDDEN = {
    ("sim", "analysis"), ("analysis", "sim"),
    ("sim", "core"), ("sim", "studies"), ("sim", "paper"), ("sim", "application"), ("sim", "cli"),
    ("analysis", "core"), ("analysis", "studies"), ("analysis", "paper"),
    ("analysis", "application"), ("analysis", "cli"),
    ("core", "studies"), ("core", "paper"), ("core", "application"), ("core", "cli"),
    ("studies", "paper"), ("studies", "application"), ("studies", "cli"),
    ("paper", "application"), ("paper", "cli"),
    ("application", "cli"),
}


def violations(root: Path) -> list[str]:
    """Every forbidden arrow and every lazy cross-package import under ``root``."""
    out = []
    for e in import_edges(root):
        src, dst = layer(e.source), layer(e.target)
        if e.target == "adrc_design" and src != "core":
            dst = "core"
        where = f"{e.source}:{e.line} imports {e.target}"
        if (src, dst) in FORBIDDEN:
            out.append(f"{where}: {src} -> {dst} is forbidden")
            continue
        cross = e.source.split(".")[0] != e.target.split(".")[0]
        if src == "core" and dst in ("sim", "analysis") and not e.lazy:
            out.append(f"{where}: the core imports {dst} only inside functions")
        elif cross and e.lazy and src not in ("core", "cli") and not e.target.startswith(LAZY_OK):
            out.append(f"{where}: cross-package imports stand at module top")
    return sorted(set(out))


def test_layering_holds():
    assert violations(ROOT) == []


def test_edges_are_found():
    """The parser sees the arrows the layers are made of (a checker that finds none passes all)."""
    edges = import_edges(ROOT)
    pairs = {(layer(e.source), layer(e.target)) for e in edges}
    assert ("paper", "sim") in pairs and ("application", "paper") in pairs
    assert ("cli", "application") in pairs and ("core", "core") in pairs
    assert ("studies", "sim") in pairs and ("studies", "core") in pairs
    assert ("paper", "studies") in pairs and ("application", "studies") in pairs


def test_only_the_application_imports_the_paper():
    """Every import of ``adrc_design.paper`` comes from the paper itself or the application."""
    importers = {layer(e.source) for e in import_edges(ROOT)
                 if e.target.startswith("adrc_design.paper")}
    assert importers and importers <= {"paper", "application", "cli"}, importers


@pytest.mark.parametrize("module, line, expected", [
    ("sim/scenario.py", "import analysis\n", "sim -> analysis is forbidden"),
    ("analysis/margins.py", "from adrc_design import LADRCDesign\n", "analysis -> core is forbidden"),
    ("adrc_design/design.py", "from adrc_design.paper import constants\n", "core -> paper is forbidden"),
    ("adrc_design/case.py", "def _f():\n    from adrc_design.paper import paper_case\n",
     "core -> paper is forbidden"),
    ("adrc_design/design.py", "from adrc_design.studies import simulation\n",
     "core -> studies is forbidden"),
    # the export's precision check takes a case's loop as an argument, never imports it
    ("adrc_design/export/precision.py", "def _f():\n    from ..studies.wordlength import CaseLoop\n",
     "core -> studies is forbidden"),
    ("adrc_design/studies/robustness.py", "from adrc_design.paper import constants\n",
     "studies -> paper is forbidden"),
    ("adrc_design/studies/population/spec.py", "from ...paper.baselines import baseline_rule\n",
     "studies -> paper is forbidden"),
    ("adrc_design/studies/tuning/cost.py", "from adrc_design.config import Config\n",
     "studies -> application is forbidden"),
    ("adrc_design/design.py", "import sim.scenario\n", "the core imports sim only inside functions"),
    ("adrc_design/paper/design.py", "from adrc_design.config import Config\n",
     "paper -> application is forbidden"),
    ("adrc_design/report/_base.py", "from adrc_design.cli import main\n",
     "application -> cli is forbidden"),
    ("adrc_design/paper/design.py", "def _f():\n    from sim.scenario import Scenario\n",
     "cross-package imports stand at module top"),
])
def test_planted_import_is_caught(tmp_path, module, line, expected):
    for pkg in PACKAGES:
        shutil.copytree(ROOT / pkg, tmp_path / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    target = tmp_path / module
    target.write_text(target.read_text(encoding="utf-8") + "\n" + line, encoding="utf-8")
    found = violations(tmp_path)
    assert any(expected in v for v in found), found
