"""Every public function, class and method has a numpydoc docstring that matches its signature.

A meta-test in the spirit of python-control's docstring checks. Public means: listed in the
``__all__`` of a public module (no leading underscore in any component of its name) of the
core (``adrc_design`` without the application layer ``cli``, ``report``, ``config``; the
``paper`` case included), of ``analysis`` and of ``sim``, found by walking the packages with
:mod:`pkgutil`. Each object is checked once, under the module that defines it (a re-export
from a package ``__init__`` is the same object), plus the public methods its class defines
(properties excluded).

For each one, the docstring parsed by :class:`numpydoc.docscrape.NumpyDocString` must have

* a summary line;
* when the signature has parameters (``self``/``cls``, ``*args``/``**kwargs`` and names with a
  leading underscore left out), a ``Parameters`` section whose names equal the signature's, in
  order (``a, b : float`` documents two names). A class is checked against its constructor; a
  dataclass may document its fields under ``Attributes`` instead (every field, in order; other
  attributes may be listed between them).

Functions and classes of private modules are checked when a public module exports them; the
test id then names the private module that defines them (the file to edit).
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import pkgutil
import warnings

import pytest

numpydoc_docscrape = pytest.importorskip(
    "numpydoc.docscrape", reason="numpydoc is not installed (pip install '.[test]')")

#: packages walked, and module prefixes left out (the application layer)
PACKAGES = ("adrc_design", "analysis", "sim")
EXCLUDED = ("adrc_design.cli", "adrc_design.report", "adrc_design.config")


def _public_modules() -> list[str]:
    names = []
    for package in PACKAGES:
        pkg = importlib.import_module(package)
        names.append(package)
        for info in pkgutil.walk_packages(pkg.__path__, package + "."):
            if any(part.startswith("_") for part in info.name.split(".")):
                continue
            if any(info.name == ex or info.name.startswith(ex + ".") for ex in EXCLUDED):
                continue
            names.append(info.name)
    return sorted(names)


def _plain(obj):
    """The Python function behind a wrapper (functools caches, numba dispatchers)."""
    obj = inspect.unwrap(obj)
    return getattr(obj, "py_func", obj)


def _is_checked(obj) -> bool:
    return inspect.isclass(obj) or inspect.isfunction(_plain(obj))


def _collect() -> list[tuple[str, object, str]]:
    """``(id, object, kind)`` for every public callable, once each, sorted by id."""
    seen: dict[int, tuple[str, object, str]] = {}
    missing: list[tuple[str, object, str]] = []
    for modname in _public_modules():
        module = importlib.import_module(modname)
        for name in getattr(module, "__all__", ()):
            try:
                obj = getattr(module, name)
            except AttributeError:  # a stale __all__ entry fails under its own name
                missing.append((f"{modname}.{name}", None, "missing"))
                continue
            if not _is_checked(obj) or id(obj) in seen:
                continue
            home = getattr(obj, "__module__", None) or modname
            try:
                home_all = getattr(importlib.import_module(home), "__all__", ())
            except ImportError:
                home_all = ()
            # the defining module's name when it exports the object too, else this module's
            where = home if name in home_all else modname
            kind = "class" if inspect.isclass(obj) else "function"
            seen[id(obj)] = (f"{where}.{name}", obj, kind)
            if inspect.isclass(obj):
                for mname, member in vars(obj).items():
                    if mname.startswith("_") or isinstance(member, property):
                        continue
                    if isinstance(member, (classmethod, staticmethod)):
                        func, mkind = member.__func__, type(member).__name__
                    elif inspect.isfunction(member):
                        func, mkind = member, "method"
                    else:  # functools.cached_property, nested classes, constants
                        continue
                    key = f"{where}.{name}.{mname}"
                    seen[id(func)] = (key, func, mkind)
    return sorted([*seen.values(), *missing], key=lambda item: item[0])


def _signature_names(obj, kind: str) -> list[str]:
    target = obj if kind == "class" else _plain(obj)
    try:
        sig = inspect.signature(target)
    except (TypeError, ValueError):  # builtins without a signature: nothing to compare
        return []
    names = []
    for i, p in enumerate(sig.parameters.values()):
        if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
            continue
        if i == 0 and kind in ("method", "classmethod") and p.name in ("self", "cls"):
            continue
        if p.name.startswith("_"):  # a private parameter or field is not public API
            continue
        names.append(p.name)
    return names


def _documented(section) -> list[str]:
    names = []
    for item in section:
        for name in item.name.split(","):
            name = name.strip()
            if name and not name.startswith("*"):
                names.append(name)
    return names


def _parse(obj):
    doc = inspect.getdoc(obj)
    if not doc:
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an unknown section is a defect of the docstring
        return numpydoc_docscrape.NumpyDocString(doc)


def _problems(obj, kind: str) -> list[str]:
    if kind == "missing":
        return ["listed in the module's __all__, but the module has no such attribute"]
    target = obj if kind == "class" else _plain(obj)
    if kind == "class":
        own = target.__doc__
        # a dataclass without a docstring gets its signature as __doc__
        if own is None or (dataclasses.is_dataclass(target) and own.startswith(target.__name__ + "(")):
            return ["no docstring"]
    try:
        doc = _parse(target)
    except (ValueError, Warning) as exc:  # numpydoc refuses the docstring
        return [f"numpydoc cannot parse the docstring: {exc}"]
    if doc is None:
        return ["no docstring"]
    problems = []
    if not "".join(doc["Summary"]).strip():
        problems.append("no summary line")
    expected = _signature_names(obj, kind)
    if not expected:
        return problems
    params = _documented(doc["Parameters"])
    if kind == "class" and dataclasses.is_dataclass(obj) and params != expected:
        attrs = _documented(doc["Attributes"])
        if [a for a in attrs if a in expected] == expected:
            return problems
        problems.append(f"fields {expected} are documented neither under Parameters "
                        f"({params}) nor under Attributes ({attrs})")
    elif params != expected:
        if not params:
            problems.append(f"no Parameters section (signature: {expected})")
        else:
            problems.append(f"Parameters {params} do not match the signature {expected}")
    return problems


_ITEMS = _collect()


def test_the_walk_found_the_core():
    """The collection is not vacuous: the main entry points of every layer are in it."""
    ids = {item_id for item_id, _, _ in _ITEMS}
    for expected in ("adrc_design.design.LADRCDesign", "adrc_design.runtime.LADRCController",
                     "adrc_design.symbolic.eso_gains", "analysis.margins.margins",
                     "sim.closed_loop.simulate"):
        assert expected in ids, expected
    assert not any(i.startswith(EXCLUDED) for i in ids)


@pytest.mark.parametrize("obj, kind", [(o, k) for _, o, k in _ITEMS],
                         ids=[i for i, _, _ in _ITEMS])
def test_numpydoc_docstring(obj, kind):
    problems = _problems(obj, kind)
    assert not problems, "; ".join(problems)
