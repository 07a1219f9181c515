"""Every public function, class and method of :mod:`analysis` has a numpydoc docstring.

Public: listed in ``__all__`` of ``analysis`` or of one of its modules (private modules
included when a public one exports from them), plus the public methods and properties a
public class defines.  Each needs a summary line; callables with parameters need a
``Parameters`` section whose names equal the signature's in order (``self``, ``*args`` and
``**kwargs`` left out; ``a, b : float`` documents two names).  A dataclass may document its
fields under ``Attributes`` instead.  Functions also need a ``Returns`` section (unless
they return None by annotation or are properties, whose summary says what they return).
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import pkgutil

import pytest

docscrape = pytest.importorskip("numpydoc.docscrape")

import analysis


def _modules():
    names = ["analysis"]
    for info in pkgutil.iter_modules(analysis.__path__, "analysis."):
        names.append(info.name)
    return names


def _items():
    seen = {}
    for modname in _modules():
        mod = importlib.import_module(modname)
        for name in getattr(mod, "__all__", ()):
            obj = getattr(mod, name)
            if not (inspect.isclass(obj) or inspect.isfunction(obj)):
                continue
            if id(obj) in seen:
                continue
            home = f"{obj.__module__}.{obj.__qualname__}"
            seen[id(obj)] = (home, obj)
            if inspect.isclass(obj):
                for attr, member in vars(obj).items():
                    if attr.startswith("_"):
                        continue
                    if inspect.isfunction(member) or isinstance(member, property):
                        seen[id(member)] = (f"{home}.{attr}", member)
    return sorted(seen.values(), key=lambda t: t[0])


def _names(params):
    out = []
    for p in params:
        out += [n.strip() for n in p.name.split(",") if n.strip()]
    return out


def _expected(obj):
    target = obj.__init__ if inspect.isclass(obj) else obj
    try:
        sig = inspect.signature(target)
    except (TypeError, ValueError):  # pragma: no cover - builtins
        return []
    return [p.name for p in sig.parameters.values()
            if p.name not in ("self", "cls") and not p.name.startswith("_")
            and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]


ITEMS = _items()


def test_collection_is_not_vacuous():
    ids = {i for i, _ in ITEMS}
    for expected in ("analysis.margins.margins", "analysis.loops.loops",
                     "analysis.loops.Loops.stability", "analysis._results.Margins"):
        assert expected in ids, expected


@pytest.mark.parametrize("obj", [o for _, o in ITEMS], ids=[i for i, _ in ITEMS])
def test_numpydoc(obj):
    if isinstance(obj, property):
        doc = docscrape.NumpyDocString(inspect.getdoc(obj.fget) or "")
        assert "".join(doc["Summary"]).strip(), "no summary line"
        return
    doc = docscrape.NumpyDocString(inspect.getdoc(obj) or "")
    assert "".join(doc["Summary"]).strip(), "no summary line"
    expected = _expected(obj)
    documented = _names(doc["Parameters"])
    if inspect.isclass(obj) and dataclasses.is_dataclass(obj) and documented != expected:
        attrs = _names(doc["Attributes"])
        assert [a for a in attrs if a in expected] == expected, (
            f"dataclass fields {expected} not documented in order (Attributes: {attrs})")
    else:
        assert documented == expected, f"Parameters {documented} != signature {expected}"
    if inspect.isfunction(obj):
        returns_none = inspect.signature(obj).return_annotation in (None, "None")
        assert returns_none or doc["Returns"], "no Returns section"
