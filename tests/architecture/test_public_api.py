"""The public API: every package lists it in ``__all__``, and every listed function and class has a
numpydoc docstring (a ``Parameters`` section when it takes two or more arguments), in the spirit of
python-control's ``docstrings_test``."""
from __future__ import annotations

import importlib
import inspect

import pytest

pytestmark = pytest.mark.unit

PACKAGES = ("armcosim", "armcosim.errors", "armcosim.scenario", "armcosim.master", "armcosim.master.fmi",
            "armcosim.sweep", "armcosim.papers", "armcosim.results", "armcosim.plotting", "armcosim.figures")
#: Public functions still without a Parameters section (to be documented; do not add to this list).
UNDOCUMENTED: set[str] = set()


def _public():
    for name in PACKAGES:
        mod = importlib.import_module(name)
        assert hasattr(mod, "__all__"), f"{name} has no __all__"
        for attr in mod.__all__:
            yield f"{name}.{attr}", getattr(mod, attr)


def test_every_listed_name_exists_and_is_documented():
    missing = [n for n, obj in _public() if (inspect.isclass(obj) or inspect.isfunction(obj))
               and not (obj.__doc__ or "").strip()]
    assert missing == []


def test_functions_with_arguments_document_them():
    bad = []
    for name, obj in _public():
        if not inspect.isfunction(obj) or name in UNDOCUMENTED:
            continue
        params = [p for p in inspect.signature(obj).parameters if p != "self"]
        doc = obj.__doc__ or ""
        if "Parameters are those of :func:" in doc:       # documented once, where they are
            continue
        if len(params) >= 2 and "Parameters\n" not in doc:
            bad.append(name)
        elif "Parameters\n" in doc:
            bad += [f"{name}({p})" for p in params if p not in doc and not p.startswith("_")
                    and f"**{p}" not in doc and p not in ("kw", "kwargs")]
    assert bad == []


def test_the_undocumented_list_only_shrinks():
    names = dict(_public())
    still = {n for n in UNDOCUMENTED if n in names and "Parameters\n" not in (names[n].__doc__ or "")}
    assert still == UNDOCUMENTED, f"documented now, drop from UNDOCUMENTED: {sorted(UNDOCUMENTED - still)}"
