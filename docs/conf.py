"""Sphinx configuration of the adrc-design documentation.

Build (the test command runs the same, warnings as errors, in ``tests/test_docs.py``)::

    sphinx-build -W --keep-going -b html docs docs/_build/html

Two kinds of page are written into the source tree at build time (both ignored by git, see
``docs/.gitignore``):

* ``api/generated/``: one page per public module, found by walking the packages the same way
  ``tests/test_docstrings.py`` does, so a module added or moved by a later change is documented
  without editing this file (edit :data:`API_GROUPS` / :data:`API_EXCLUDED` to change what is
  shown);
* ``notebooks/``: copies of the repository's ``notebooks/*.ipynb``. Sphinx reads documents only
  from inside its source directory; a copy made here works on every platform and in a fresh
  clone, where a symbolic link into ``../notebooks`` depends on the file system and on git's
  ``core.symlinks`` setting.
"""

from __future__ import annotations

import importlib
import inspect
import os
import pkgutil
import sys
from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as _version
from pathlib import Path

from sphinx.util import logging

logger = logging.getLogger("adrc_design.docs")
_MISSING: set[tuple[str, str]] = set()
#: ``(name, id(object))`` -> the module whose page documents it (see :func:`_owners`)
_OWNERS: dict[tuple[str, int], str] = {}

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
# document the working tree, not whatever copy happens to be installed
sys.path.insert(0, str(ROOT))
os.environ.setdefault("MPLBACKEND", "Agg")

project = "adrc-design"
author = "adrc-design developers"
copyright = "adrc-design developers"
try:
    release = _version("adrc-design")
except PackageNotFoundError:  # pragma: no cover - not installed: the docs still build
    release = "0.1.0"
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "myst_nb",
]

source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
root_doc = "index"
exclude_patterns = ["_build", "**.ipynb_checkpoints", "README.md"]

# alabaster ships with Sphinx: no network at build time, no extra dependency
# (pydata-sphinx-theme would add a package and its assets for no content we need)
html_theme = "alabaster"
html_theme_options = {
    "description": "Linear ADRC: design, analysis, tuning",
    "fixed_sidebar": False,
    "page_width": "1100px",
    "body_max_width": "none",
}
html_static_path: list[str] = []
html_title = "adrc-design"

# --- autodoc / numpydoc -------------------------------------------------------------------
# members are listed explicitly on the generated pages (what the module's __all__ exports)
autodoc_default_options = {"member-order": "bysource"}
autodoc_typehints = "none"  # numpydoc's Parameters sections carry the types
# numpydoc's own member tables would duplicate autodoc's :members: (and warn on toctrees)
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_attributes_as_param_list = True

# --- notebooks (myst-nb) --------------------------------------------------------------------
# OFF in the test build: the notebooks are executed by the test command itself (nbmake), so the
# docs test only checks that they render; set ADRC_DOCS_NB_EXECUTE=cache (or force) to build
# the pages with outputs.
nb_execution_mode = os.environ.get("ADRC_DOCS_NB_EXECUTE", "off")
nb_execution_timeout = 600
nb_execution_raise_on_error = True
myst_enable_extensions = ["colon_fence", "dollarmath"]
myst_heading_anchors = 3

# ----------------------------------------------------------------------------------------------
#: (title, intro, package prefixes) of the API reference, in page order; a module belongs to the
#: group of its longest matching prefix (``adrc_design.paper.x`` to the paper case)
API_GROUPS = [
    ("Core", ("Symbolic derivation, numeric designs, the runtime controller, the generic "
              "baseline rules and the Case. Imports neither ``sim`` nor ``analysis`` at module "
              "level."),
     ("adrc_design",)),
    ("Studies", ("Generic studies of a Case: simulation, the tuning problem and solver, "
                 "robustness, populations, time-domain figures. Never import the paper case."),
     ("adrc_design.studies",)),
    ("The paper case", ("The paper as one case study: its constants, plant, scenario, "
                        "baselines' rule, results and ``paper_case()``."),
     ("adrc_design.paper",)),
    ("Frequency-domain analysis", ("Loops, margins, sensitivities and figures on "
                                   "python-control systems (imports neither ``adrc_design`` "
                                   "nor ``sim``)."),
     ("analysis",)),
    ("Time-domain simulation", ("Hysteresis, the piezo actuator, the scenario signals, "
                                "closed-loop kernels and metrics (imports neither "
                                "``adrc_design`` nor ``analysis``)."),
     ("sim",)),
    ("The application", ("Case files (``config``), the report and its sections, the command "
                         "line and its verbs: the only layer that imports the paper case. "
                         "The verbs are described for users in the guide."),
     ("adrc_design.config", "adrc_design.report", "adrc_design.cli")),
]
#: module prefixes left out of the reference (none: every public module has its page)
API_EXCLUDED: tuple[str, ...] = ()


def public_modules(package: str) -> list[str]:
    """``package`` and its submodules without a leading underscore in any component."""
    pkg = importlib.import_module(package)
    names = [package]
    for info in pkgutil.walk_packages(pkg.__path__, package + "."):
        if any(part.startswith("_") for part in info.name.split(".")):
            continue
        names.append(info.name)
    return sorted(names)


def _group_of(modname: str) -> int | None:
    if any(modname == ex or modname.startswith(ex + ".") for ex in API_EXCLUDED):
        return None
    best = None
    for i, (_, _, prefixes) in enumerate(API_GROUPS):
        for p in prefixes:
            matches = modname == p or modname.startswith(p + ".")
            if matches and (best is None or len(p) > best[1]):
                best = (i, len(p))
    return None if best is None else best[0]


def _write_if_changed(path: Path, text: str) -> None:
    # unchanged files keep their mtime, so an incremental build does not re-read them
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")


def _exports(modname: str) -> list[tuple[str, object]]:
    mod = importlib.import_module(modname)
    out = []
    for name in getattr(mod, "__all__", ()):
        try:
            out.append((name, getattr(mod, name)))
        except AttributeError:  # a warning (an error under -W) that names the stale entry
            if (modname, name) not in _MISSING:
                _MISSING.add((modname, name))
                logger.warning("%s.__all__ lists %r, which the module does not have", modname, name)
    return out


def _owners(modules: list[str]) -> dict[tuple[str, int], str]:
    """``(name, id(object))`` -> the one module whose page documents it.

    A class or function belongs to the module that defines it when that module is public and
    exports it; otherwise (a private module, or data with no ``__module__``) to the deepest
    public module that exports the identical object. Other modules only link to it.
    """
    exporters: dict[tuple[str, int], list[str]] = {}
    for modname in modules:
        for name, obj in _exports(modname):
            if not inspect.ismodule(obj):  # a submodule has its own page
                exporters.setdefault((name, id(obj)), []).append(modname)
    owners = {}
    for key, mods in exporters.items():
        obj_home = None
        for modname in mods:
            obj = getattr(importlib.import_module(modname), key[0])
            if isinstance(obj, type) or inspect.isroutine(inspect.unwrap(obj)):
                obj_home = getattr(obj, "__module__", None)
            break
        owners[key] = obj_home if obj_home in mods else max(mods, key=lambda m: (m.count("."), m))
    return owners


def _attr_docs(modname: str) -> set[str]:
    """Module-level names with a ``#:`` doc comment (what autodata can document)."""
    from sphinx.errors import PycodeError
    from sphinx.pycode import ModuleAnalyzer

    try:
        docs = ModuleAnalyzer.for_module(modname).find_attr_docs()
    except PycodeError:  # no source (compiled module): document nothing extra
        return set()
    return {name for scope, name in docs if scope == ""}


def _summary(obj) -> str:
    doc = inspect.getdoc(obj) or ""
    return doc.strip().split("\n\n")[0].replace("\n", " ")


def _directive(modname: str, name: str, obj) -> list[str]:
    target = f"{modname}.{name}"
    if isinstance(obj, type):
        directive = "autoexception" if issubclass(obj, BaseException) else "autoclass"
        lines = [f".. {directive}:: {target}", "   :members:"]
        if obj.__bases__ != (object,):  # "Bases: object" on every plain class says nothing
            lines.append("   :show-inheritance:")
        return lines + [""]
    if inspect.isroutine(inspect.unwrap(obj)):  # functions, cached functions
        return [f".. autofunction:: {target}", ""]
    if name in _attr_docs(modname):
        return [f".. autodata:: {target}", "   :no-value:", ""]
    # no doc comment: autodata would show the docstring of the value's type (e.g. ndarray's)
    return [f".. py:data:: {name}", ""]


def _module_page(modname: str, owners: dict[tuple[str, int], str]) -> str:
    title = f"``{modname}``"
    lines = [title, "=" * len(title), "", f".. automodule:: {modname}", ""]
    exports = _exports(modname)
    submodules = [o for _, o in exports if inspect.ismodule(o)]
    exports = [(n, o) for n, o in exports if not inspect.ismodule(o)]
    elsewhere = [(n, o) for n, o in exports if owners[(n, id(o))] != modname]
    here = [(n, o) for n, o in exports if owners[(n, id(o))] == modname]
    if submodules:
        lines += [".. rubric:: Submodules exported here", ""]
        lines += [f"* :py:mod:`{o.__name__}`" for o in submodules]
        lines.append("")
    if elsewhere:
        # a plain list: autosummary refuses entries under the page's own package
        lines += [".. rubric:: Exported here, documented where they are defined", ""]
        for n, o in elsewhere:
            ref = f":py:obj:`~{owners[(n, id(o))]}.{n}`"
            summary = _summary(o) if (isinstance(o, type) or inspect.isroutine(inspect.unwrap(o))) else ""
            lines.append(f"* {ref}" + (f": {summary}" if summary else ""))
        lines.append("")
    for name, obj in here:
        lines += _directive(modname, name, obj)
    return "\n".join(lines)


def write_api_pages() -> None:
    """Write ``api/generated/<module>.rst`` and the grouped toctrees ``api/groups.rst.inc``."""
    out = DOCS / "api" / "generated"
    groups: list[list[str]] = [[] for _ in API_GROUPS]
    for package in ("adrc_design", "analysis", "sim"):
        for modname in public_modules(package):
            g = _group_of(modname)
            if g is not None:
                groups[g].append(modname)
    modules = [m for mods in groups for m in mods]
    owners = _owners(modules)
    _OWNERS.update(owners)
    wanted = set()
    for modname in modules:
        _write_if_changed(out / f"{modname}.rst", _module_page(modname, owners))
        wanted.add(f"{modname}.rst")
    for stale in out.glob("*.rst"):
        if stale.name not in wanted:
            stale.unlink()
    lines = []
    for (title, intro, _), mods in zip(API_GROUPS, groups):
        if not mods:
            continue
        lines += [title, "-" * len(title), "", intro, "", ".. toctree::", "   :maxdepth: 1", ""]
        lines += [f"   generated/{m}" for m in mods]
        lines.append("")
    _write_if_changed(DOCS / "api" / "groups.rst.inc", "\n".join(lines))


def copy_notebooks() -> None:
    """Copy ``notebooks/*.ipynb`` into ``docs/notebooks/`` (see the module docstring)."""
    src = ROOT / "notebooks"
    dst = DOCS / "notebooks"
    dst.mkdir(exist_ok=True)
    names = {p.name for p in src.glob("*.ipynb")}
    for name in sorted(names):
        data = (src / name).read_bytes()
        target = dst / name
        if not target.exists() or target.read_bytes() != data:
            target.write_bytes(data)
    for stale in dst.glob("*.ipynb"):
        if stale.name not in names:
            stale.unlink()


def _import_dotted(name: str):
    """The object a dotted name denotes (the longest importable module, then attributes)."""
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        try:
            for attr in parts[i:]:
                obj = getattr(obj, attr)
        except AttributeError:
            return None
        return obj
    return None


def resolve_reexport(app, env, node, contnode):
    """Resolve a Python reference to a name where it is re-exported (``adrc_design.paper.paper_case``,
    ``sim.LTIModel``) to the page that documents it: names are documented once, where they
    are defined, and a docstring may cite them through the package that exports them."""
    if node.get("refdomain") != "py":
        return None
    target = node.get("reftarget", "")
    module = node.get("py:module")
    domain = env.get_domain("py")
    for candidate in ([f"{module}.{target}"] if module else []) + [target]:
        parts = candidate.split(".")
        # the longest prefix that is a documented name; attributes after it follow its page
        for i in range(len(parts), 1, -1):
            obj = _import_dotted(".".join(parts[:i]))
            owner = None if obj is None else _OWNERS.get((parts[i - 1], id(obj)))
            if owner is None:
                continue
            full = ".".join([owner, *parts[i - 1:]])
            if full == candidate:
                break
            found = domain.resolve_xref(env, node["refdoc"], app.builder, node["reftype"], full,
                                        node, contnode)
            if found is not None:
                return found
            break
    return None


def setup(app):
    """Register :func:`resolve_reexport` (the reference of a re-exported name)."""
    app.connect("missing-reference", resolve_reexport)
    return {"parallel_read_safe": True}


write_api_pages()
copy_notebooks()
