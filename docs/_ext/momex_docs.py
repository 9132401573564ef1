"""Local Sphinx helpers of the momex_opt site (loaded by ``docs/conf.py``).

* :func:`write_api_pages` writes one reStructuredText page per module of the API
  reference (``api/<module>.rst``, from the module's ``__all__`` or, without one, what
  it defines); autosummary then generates a page per object from their tables;
* :func:`read_percent_script` reads a jupytext percent script as a notebook for
  myst-nb, with the Python lexer set (the scripts carry no kernelspec);
* :func:`note_not_executed` puts a note on every notebook page that it was rendered
  without being executed;
* :func:`fill_data_doc` gives a re-exported constant (``momex_opt.J2_EARTH``) the
  ``#:`` comment of its definition (``momex_opt.constants``), which autodoc alone
  finds only in the module that defines it.

The module pages are written here rather than by autosummary's module template
because autosummary resolves ``momex_opt.certify`` to the function ``certify`` that
the package re-exports over its subpackage of the same name.
"""

import ast
import importlib
import inspect
from pathlib import PurePosixPath
import re

import jupytext

NOT_EXECUTED = """\
# %% [markdown]
# ```{{note}}
# This page is rendered from `notebooks/{name}.py` (a jupytext percent script)
# **without executing it**: it shows the code, not its outputs or figures. The test
# suite runs every notebook top to bottom (`tests/test_notebooks.py`); to see the
# outputs run `python notebooks/{name}.py`, or open it as a notebook with
# `jupytext --to notebook notebooks/{name}.py`.
# ```

"""


def read_percent_script(text):
    """Read a jupytext percent script (``py:percent``) as a notebook node.

    Parameters
    ----------
    text : str
        The script's text.

    Returns
    -------
    nbformat.NotebookNode
        The notebook, with ``language_info`` naming Python so that myst-nb highlights
        the code cells.
    """
    nb = jupytext.reads(text, fmt="py:percent")
    nb.metadata.setdefault("language_info", {"name": "python", "pygments_lexer": "ipython3"})
    return nb


def note_not_executed(app, docname, source):
    """Insert the "not executed" note after a notebook page's first (title) cell."""
    if not docname.startswith("notebooks/"):
        return
    text = source[0]
    cells = [m.start() for m in re.finditer(r"^# %%", text, re.M)]
    if len(cells) < 2:
        return
    note = NOT_EXECUTED.format(name=PurePosixPath(docname).name)
    source[0] = text[:cells[1]] + note + text[cells[1]:]


def data_doc(module, name, depth=5):
    """The ``#:`` comment of a module constant, followed through ``from x import name``.

    Parameters
    ----------
    module : str
        Dotted name of the module that exports the constant.
    name : str
        The constant's name there.
    depth : int
        How many re-exports to follow.

    Returns
    -------
    list of str
        The comment's lines; empty if none is found.
    """
    from sphinx.pycode import ModuleAnalyzer
    from sphinx.errors import PycodeError

    try:
        analyzer = ModuleAnalyzer.for_module(module)
        docs = analyzer.find_attr_docs()
    except PycodeError:
        return []
    if ("", name) in docs:
        return [line for line in docs["", name] if line.strip()]
    if depth == 0:
        return []
    package = module if hasattr(importlib.import_module(module), "__path__") else \
        module.rpartition(".")[0]
    for node in ast.walk(ast.parse(analyzer.code)):
        if isinstance(node, ast.ImportFrom) and any(
                (a.asname or a.name) == name for a in node.names):
            base = package
            for _ in range(node.level - 1):
                base = base.rpartition(".")[0]
            source = ".".join(p for p in (base if node.level else "", node.module or "") if p)
            original = next(a.name for a in node.names if (a.asname or a.name) == name)
            return data_doc(source, original, depth - 1)
    return []


def fill_data_doc(app, what, name, obj, options, lines):
    """autodoc-process-docstring: a constant's page gets its definition's comment."""
    if what != "data":
        return
    module, _, attr = name.rpartition(".")
    found = data_doc(module, attr)
    if found:
        lines[:] = found + [""]


def shared_with_top(module, package="momex_opt"):
    """Public names of a module that are the same objects as top-level package names.

    Parameters
    ----------
    module : str
        Dotted name of a subpackage or module, e.g. ``"momex_opt.sim"``.
    package : str
        The top-level package whose ``__all__`` is documented on its own page.

    Returns
    -------
    list of str
        The names, sorted; empty for the package itself. The API pages document these
        once, on the package's page, and link to it from the module's page.
    """
    if module == package:
        return []
    top = importlib.import_module(package)
    mod = importlib.import_module(module)
    return sorted(k for k in public_names(mod)
                  if k in top.__all__ and getattr(mod, k, None) is getattr(top, k))


def public_names(mod):
    """A module's ``__all__`` or, without one, the public names it defines itself.

    Parameters
    ----------
    mod : module

    Returns
    -------
    list of str
        Functions and classes whose ``__module__`` is ``mod``, and constants with a
        ``#:`` comment in its source, in ``__all__`` or source order.
    """
    if hasattr(mod, "__all__"):
        return list(mod.__all__)
    from sphinx.pycode import ModuleAnalyzer

    documented = {name for ns, name in ModuleAnalyzer.for_module(mod.__name__).find_attr_docs()
                  if not ns}
    return [k for k, v in vars(mod).items() if not k.startswith("_") and (
        k in documented or ((inspect.isroutine(v) or inspect.isclass(v))
                            and getattr(v, "__module__", None) == mod.__name__))]


def kind(obj):
    """``"Functions"``, ``"Classes"``, ``"Exceptions"`` or ``"Constants"``."""
    if inspect.isclass(obj):
        return "Exceptions" if issubclass(obj, BaseException) else "Classes"
    if inspect.isroutine(obj):
        return "Functions"
    return "Constants"


def own_names(module, package="momex_opt"):
    """The names a module's page documents on pages of their own, by kind.

    Parameters
    ----------
    module : str
        Dotted module name.
    package : str
        The top-level package.

    Returns
    -------
    dict of str to list of str
        ``"Functions"``, ``"Classes"``, ``"Exceptions"``, ``"Constants"``: the
        module's public names less those shared with the package's top level.
    """
    mod = importlib.import_module(module)
    shared = shared_with_top(module, package)
    groups = {"Functions": [], "Classes": [], "Exceptions": [], "Constants": []}
    for name in public_names(mod):
        if name not in shared:
            groups[kind(getattr(mod, name))].append(name)
    return groups


def module_page(module, package="momex_opt", objects="../generated"):
    """The reStructuredText of one module's API page.

    Parameters
    ----------
    module : str
        Dotted module name.
    package : str
        The top-level package (its names are documented on its own page).
    objects : str
        Folder of the per-object pages, relative to the module page.

    Returns
    -------
    str
    """
    mod = importlib.import_module(module)
    shared = shared_with_top(module, package)
    groups = own_names(module, package)
    title = module.replace("_", r"\_")
    lines = [title, "=" * len(title), ""]
    parent, _, last = module.rpartition(".")
    if parent and getattr(importlib.import_module(parent), last, None) is not mod:
        # the parent exports an object of the same name (the function certify over the
        # subpackage certify): that object keeps the target name, this page is reached
        # through the table of contents
        other = getattr(importlib.import_module(parent), last)
        lines += [".. note::", "",
                  f"   ``{parent}.{last}`` as an attribute is the {kind(other)[:-1].lower()}",
                  f"   :obj:`{parent}.{last}`, which ``{parent}`` exports over this module's",
                  f"   name; this module's own names are reached with ``from {module} import",
                  "   ...``. Its name is not a cross-reference target here.", ""]
        lines += [f".. automodule:: {module}", "   :no-members:", "   :no-index:", ""]
    else:
        lines += [f".. automodule:: {module}", "   :no-members:", ""]
    lines += [f".. currentmodule:: {module}", ""]
    for group, names in groups.items():
        if names:
            lines += [f".. rubric:: {group}", "", ".. autosummary::", f"   :toctree: {objects}"]
            lines += ["   :nosignatures:"] if group != "Constants" else []
            lines += [""] + [f"   {n}" for n in names] + [""]
    if shared:
        lines += [".. rubric:: Also in the top-level namespace", "",
                  f"These names of ``{module}`` are the objects that ``import {package}``",
                  f"exports, documented once, on the :mod:`{package}` page.", "",
                  ".. autosummary::", "   :nosignatures:", ""]
        lines += [f"   ~{package}.{n}" for n in shared] + [""]
    return "\n".join(lines)


def write_api_pages(app, config):
    """config-inited: write ``api/<module>.rst`` for each of ``momex_api_modules``.

    A page is rewritten only when its text changes (incremental builds stay
    incremental); pages of modules no longer listed, and per-object pages in
    ``generated/`` of names no longer public, are removed (else the build would fail on
    a page that no table of contents reaches). Both folders are generated and
    git-ignored. ``autosummary_generate`` is set to these module pages, the only pages
    with autosummary tables, so that their stubs are generated on an incremental build
    too (autosummary's default scans only the documents of the previous build).
    """
    folder = app.srcdir / "api"
    folder.mkdir(exist_ok=True)
    wanted, stubs = {}, set()
    for module in config.momex_api_modules:
        wanted[folder / f"{module}.rst"] = module_page(module)
        stubs |= {f"{module}.{n}.rst" for names in own_names(module).values() for n in names}
    for path in folder.glob("*.rst"):
        if path not in wanted:
            path.unlink()
    for path, text in wanted.items():
        if not path.exists() or path.read_text(encoding="utf-8") != text:
            path.write_text(text, encoding="utf-8")
    for path in (app.srcdir / "generated").glob("*.rst"):
        if path.name not in stubs:
            path.unlink()
    config.autosummary_generate = [f"api/{path.name}" for path in wanted]


def setup(app):
    app.add_config_value("momex_api_modules", ["momex_opt"], "env", list)
    app.connect("config-inited", write_api_pages)
    app.connect("source-read", note_not_executed)
    app.connect("autodoc-process-docstring", fill_data_doc)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
