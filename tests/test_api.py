"""Every public name is importable from momex_opt and documented (numpydoc style)."""

import inspect

import pytest

import momex_opt as mx

PUBLIC = [n for n in mx.__all__ if not n.isupper()]


@pytest.mark.parametrize("name", PUBLIC)
def test_public_name_is_documented(name):
    obj = getattr(mx, name)
    doc = inspect.getdoc(obj)
    assert doc and len(doc) > 20, f"{name} has no docstring"
    if inspect.isfunction(obj) and inspect.signature(obj).parameters:
        # functions with arguments document them (or refer to where they are)
        assert "Parameters" in doc or "See" in doc or ":func:" in doc, name


def test_issue_names_are_exported():
    for name in ("Orbit", "chain_equilibrium", "solve_equilibrium", "critical_gain",
                 "stable_gains", "inplane_model", "outofplane_model", "paper_gain_bound"):
        assert hasattr(mx, name)
    assert callable(mx.Orbit.from_altitude)
