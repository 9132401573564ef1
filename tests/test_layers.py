"""Imports flow one way (issue 7 item 3): every module of momex_opt imports only from
its own layer or the layers below it, and no two modules import each other (directly
or round a longer cycle). The layers are those of the package docstring.

Every import statement counts, including those inside functions: a lazy import that
points up is still an upward dependency.
"""

import ast
from pathlib import Path

import pytest

import momex_opt

PACKAGE = Path(momex_opt.__file__).parent

#: layer of each top-level module or subpackage, bottom (0) to top (6)
LAYERS = {
    "constants": 0, "exceptions": 0, "_validate": 0, "results": 0, "status": 0,
    "progress": 0,
    "orbit": 1, "formation": 1,
    "linear": 2,
    "stability": 3, "certify": 3,
    "reconfiguration": 4,
    "sim": 5,
    "ocp": 6, "mpc": 6,
    # campaign reads campaign files that name problem files: it needs the problem
    # loaders, so it sits beside them (layer 8), below nothing but cli
    "problems": 8, "campaign": 8, "plots": 8, "section5": 8, "reproduce": 8, "cli": 8,
}


def module_name(path):
    """``momex_opt/sim/simulate.py`` -> ``momex_opt.sim.simulate`` (packages without __init__)."""
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports_of(name, source, is_package=False):
    """Absolute names of the momex_opt modules that ``source`` (module ``name``) imports."""
    pkg = name if is_package else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.split(".")[0] == "momex_opt"}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")
                base = base[:len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "momex_opt":
                continue
            # "from . import dynamics" imports the module momex_opt.sim.dynamics
            for a in node.names:
                sub = f"{target}.{a.name}"
                out.add(sub if _is_module(sub) else target)
    return out


def _is_module(name):
    rel = Path(*name.split(".")[1:])
    return (PACKAGE / rel).with_suffix(".py").is_file() or (PACKAGE / rel / "__init__.py").is_file()


def layer(name):
    """Layer of a module ``momex_opt.x[.y]``; None for the package itself."""
    parts = name.split(".")
    if len(parts) == 1:
        return None
    if parts[1] not in LAYERS:
        raise KeyError(f"{name}: no layer assigned in tests/test_layers.py LAYERS")
    return LAYERS[parts[1]]


def violations(name, targets):
    """Imports of ``name`` that point to a higher layer."""
    own = layer(name)
    if own is None:
        return []
    return [f"{name} (layer {own}) imports {t} (layer {layer(t)})"
            for t in sorted(targets) if t != "momex_opt" and layer(t) is not None
            and layer(t) > own]


def find_cycle(graph):
    """One import cycle of ``graph`` {module: set of modules} as a list, or None."""
    state = {}

    def visit(u, stack):
        state[u] = 1
        stack.append(u)
        for v in sorted(graph.get(u, ())):
            if state.get(v) == 1:
                return stack[stack.index(v):] + [v]
            if v not in state:
                c = visit(v, stack)
                if c:
                    return c
        stack.pop()
        state[u] = 2
        return None

    for u in sorted(graph):
        if u not in state:
            c = visit(u, [])
            if c:
                return c
    return None


def import_graph():
    graph = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        name = module_name(path)
        graph[name] = imports_of(name, path.read_text(encoding="utf-8"),
                                 is_package=path.name == "__init__.py")
    return graph


GRAPH = import_graph()


def test_every_module_has_a_layer():
    for name in GRAPH:
        layer(name)       # raises KeyError for a module missing from LAYERS


@pytest.mark.parametrize("name", sorted(GRAPH))
def test_imports_point_down(name):
    assert violations(name, GRAPH[name]) == []


def test_no_import_cycles():
    # a package's __init__ re-exports its modules, and its modules import siblings
    # through it; only module-to-module edges are checked for cycles
    graph = {u: {v for v in vs if not _is_package(v)} for u, vs in GRAPH.items()
             if not _is_package(u)}
    assert find_cycle(graph) is None


def _is_package(name):
    return (PACKAGE / Path(*name.split(".")[1:]) / "__init__.py").is_file()


# ----------------------------------------------------------- the checker itself
def test_checker_flags_a_reversed_import():
    # linear (layer 2) reaching up into the simulator (layer 5), lazily inside a function
    src = "def f():\n    from .sim.simulate import simulate\n    return simulate\n"
    got = violations("momex_opt.linear", imports_of("momex_opt.linear", src))
    assert got == ["momex_opt.linear (layer 2) imports momex_opt.sim.simulate (layer 5)"]
    # and an absolute import of a package from below it
    got = violations("momex_opt.formation", imports_of("momex_opt.formation",
                                                      "import momex_opt.certify\n"))
    assert got == ["momex_opt.formation (layer 1) imports momex_opt.certify (layer 3)"]
    # a downward import is fine
    assert violations("momex_opt.sim.controllers", imports_of(
        "momex_opt.sim.controllers", "from ..linear import along_track_projector\n")) == []


def test_checker_finds_a_cycle():
    g = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert find_cycle(g) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_checker_resolves_relative_imports():
    src = "from . import dynamics\nfrom ..formation import Equilibrium\nfrom .. import plots\n"
    assert imports_of("momex_opt.sim.simulate", src) == {
        "momex_opt.sim.dynamics", "momex_opt.formation", "momex_opt.plots"}
