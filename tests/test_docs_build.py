"""The documentation site builds with warnings as errors, and its pages hold what they
are for: the API of every public name (checked against the objects' own signatures and
``__all__``), the README's examples (checked against README.md), the notebooks' text
and code (checked against notebooks/*.py read by jupytext), the tables of docs/*.md
(checked against the Markdown), and no link to a page that is not there.

The build runs on a copy of docs/, README.md and notebooks/ in a temporary folder, with
the command of the README's "Documentation" section, so that autosummary's generated
pages never land in the working tree.
"""

from html.parser import HTMLParser
import html
import importlib
import inspect
from pathlib import Path
import re
import shutil
import subprocess
import sys

import jupytext
import pytest

import momex_opt as mx

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"

#: the subpackages and modules whose pages the API reference must have (issue 11, item 7)
API_MODULES = ["sim", "certify", "ocp", "mpc", "stability", "linear", "formation", "orbit",
               "results", "progress", "problems", "plots"]


class _Page(HTMLParser):
    """Text, ``<pre>`` blocks, links, table rows and parameter names of one HTML page."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.text, self.pre, self.hrefs, self.h1 = [], [], [], []
        self.rows = 0
        self._pre = self._h1 = 0
        self._skip = 0            # <script>, <style>: not page text
        self.params = []          # names in the "Parameters" field list
        self._field = None
        self._strong = False
        self._dt = None

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag in ("script", "style"):
            self._skip += 1
        elif tag == "pre":
            self._pre += 1
            self.pre.append("")
        elif tag == "h1" and "logo" not in attrs.get("class", ""):   # not the theme's
            self._h1 += 1
            self.h1.append("")
        elif tag == "tr":
            self.rows += 1
        elif tag == "a" and attrs.get("href"):
            self.hrefs.append(attrs["href"])
        elif tag == "strong":
            self._strong = True
        elif tag == "dt":           # a field name (Parameters) or a parameter's term
            self._dt = "field" if attrs.get("class", "").startswith("field-") else "term"

    def handle_endtag(self, tag):
        if tag in ("script", "style"):
            self._skip -= 1
        elif tag == "pre":
            self._pre -= 1
        elif tag == "h1" and self._h1:
            self._h1 -= 1
        elif tag == "strong":
            self._strong = False
        elif tag == "dt":
            self._dt = None

    def handle_data(self, data):
        if self._skip:
            return
        self.text.append(data)
        if self._pre:
            self.pre[-1] += data
        if self._h1:
            self.h1[-1] += data
        if self._dt == "field" and data.strip() not in ("", ":"):
            self._field = data.strip()
        elif self._dt == "term" and self._strong and self._field == "Parameters":
            self.params.extend(n.strip() for n in data.split(","))   # "rtol, atol : float"

    @property
    def plain(self):
        return " ".join(" ".join(self.text).split())


def read_page(path):
    assert path.is_file(), f"{path} was not built"
    page = _Page()
    page.feed(path.read_text(encoding="utf-8"))
    return page


def words(text):
    """The words of a text, markup and link targets left out, for comparing Markdown
    source with rendered HTML text."""
    text = re.sub(r"\]\([^)]*\)", "]", text)           # [label](target) -> [label]
    text = re.sub(r":\w+:`~?([^`<]*)[^`]*`", r"\1", text)  # :func:`~a.b` -> a.b
    return re.findall(r"[A-Za-z0-9]+", html.unescape(text))


def contains_run(haystack, needle):
    """True if the list ``needle`` occurs contiguously in ``haystack``."""
    n = len(needle)
    return any(haystack[i:i + n] == needle for i in range(len(haystack) - n + 1))


def markdown_table_rows(text):
    """Body and header rows of the pipe tables of a Markdown text (code fences skipped;
    tables indented inside list items counted)."""
    rows, fenced = 0, False
    for line in text.splitlines():
        if line.lstrip().startswith(("```", "~~~")):
            fenced = not fenced
        elif (not fenced and line.lstrip().startswith("|")        # a table in a list item too
              and not re.fullmatch(r"\|[\s:|-]+\|?", line.strip())):
            rows += 1
    return rows


def _tree(folder):
    """Files and folders under ``folder`` (a user's own build in _build/ left out)."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*")
                  if "_build" not in p.relative_to(folder).parts)


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """Build the site once, from a copy of the sources, with the README's command."""
    base = tmp_path_factory.mktemp("docs_site")
    skip = shutil.ignore_patterns("_build", "generated", "api", "__pycache__",
                                  ".ipynb_checkpoints")
    shutil.copytree(ROOT / "docs", base / "docs", symlinks=True, ignore=skip)
    shutil.copytree(ROOT / "notebooks", base / "notebooks", ignore=skip)
    shutil.copy2(README, base / "README.md")
    before = _tree(ROOT / "docs")

    command = re.search(r"python -m sphinx (.*) docs docs/_build/html", README.read_text(
        encoding="utf-8")).group(1).split()
    assert "-W" in command          # warnings as errors, as the README says
    out = base / "docs" / "_build" / "html"
    proc = subprocess.run([sys.executable, "-m", "sphinx", *command, "docs", str(out)],
                          cwd=base, capture_output=True, text=True, timeout=600)
    after = _tree(ROOT / "docs")
    return {"proc": proc, "out": out, "before": before, "after": after}


def test_build_passes_with_warnings_as_errors(site):
    proc = site["proc"]
    assert proc.returncode == 0, proc.stderr[-4000:]
    assert "WARNING" not in proc.stderr and "ERROR" not in proc.stderr, proc.stderr[-4000:]
    assert site["after"] == site["before"]      # the working tree's docs/ is untouched


def test_simulate_page_lists_every_parameter(site):
    page = read_page(site["out"] / "generated" / "momex_opt.simulate.html")
    assert "Simulate a formation with the nonlinear model of Eq. (44)." in page.plain
    # reference: the function's own signature, in order
    assert page.params == list(inspect.signature(mx.simulate).parameters)
    for field in ("Returns", "Raises"):
        assert field in page.text


@pytest.mark.parametrize("name", mx.__all__)
def test_every_top_level_name_has_a_page(site, name):
    page = read_page(site["out"] / "generated" / f"momex_opt.{name}.html")
    assert f"momex_opt.{name}" in page.h1[0]
    obj = getattr(mx, name)
    doc = inspect.getdoc(obj)
    if (inspect.isfunction(obj) or inspect.isclass(obj)) and doc:
        # the first line of the docstring (a summary) is on the page
        assert contains_run(words(page.plain), words(doc.splitlines()[0]))


@pytest.mark.parametrize("name", [k for k in mx.__all__ if not (
    inspect.isroutine(getattr(mx, k)) or inspect.isclass(getattr(mx, k)))])
def test_top_level_constants_carry_their_definition_comment(site, name):
    # reference: the "#:" lines right above "NAME =" in the module that assigns it
    defined = [(path, m) for path in sorted((ROOT / "momex_opt").rglob("*.py"))
               for m in [re.search(rf"((?:^#:.*\n)+)^{name} = ", path.read_text(
                   encoding="utf-8"), re.M)] if m]
    assert len(defined) == 1, defined
    comment = re.sub(r"^#: ?", "", defined[0][1].group(1), flags=re.M)
    page = read_page(site["out"] / "generated" / f"momex_opt.{name}.html")
    assert contains_run(words(page.plain), words(comment))
    assert repr(getattr(mx, name)) in page.plain or str(getattr(mx, name)) in page.plain


@pytest.mark.parametrize("module", API_MODULES)
def test_module_pages_link_every_public_name(site, module):
    mod = importlib.import_module(f"momex_opt.{module}")
    page = read_page(site["out"] / "api" / f"momex_opt.{module}.html")
    assert "momex_opt." + module in page.h1[0]
    summary = inspect.getdoc(mod).splitlines()[0]
    assert contains_run(words(page.plain), words(summary))     # the module docstring
    names = getattr(mod, "__all__", None)
    if names is None:         # the functions and classes the module itself defines
        names = [k for k, v in vars(mod).items() if not k.startswith("_")
                 and (inspect.isfunction(v) or inspect.isclass(v))
                 and v.__module__ == mod.__name__]
    assert names
    links = {h.split("#")[0] for h in page.hrefs}
    for name in names:
        shared = name in mx.__all__ and getattr(mx, name) is getattr(mod, name)
        target = f"momex_opt.{name}.html" if shared else f"momex_opt.{module}.{name}.html"
        assert f"../generated/{target}" in links, (module, name)
        assert (site["out"] / "generated" / target).is_file()


def test_examples_page_holds_the_readme_examples(site):
    readme = README.read_text(encoding="utf-8")
    part = readme.split("<!-- docs-examples-start -->")[1].split("<!-- docs-examples-end -->")[0]
    blocks = re.findall(r"```(?:python|bash)?\n(.*?)```", part, re.S)
    assert len(re.findall(r"```python\n", part)) == 4      # tests/test_readme.py runs them
    pre = [p.strip() for p in read_page(site["out"] / "examples.html").pre]
    for code in blocks:
        assert code.strip() in pre


def test_install_page_holds_the_readme_commands(site):
    readme = README.read_text(encoding="utf-8")
    pre = [p.strip() for p in read_page(site["out"] / "install.html").pre]
    for start, end in (("docs-install-start", "docs-install-end"),
                       ("docs-site-start", "docs-site-end")):
        part = readme.split(f"<!-- {start} -->")[1].split(f"<!-- {end} -->")[0]
        blocks = re.findall(r"```bash\n(.*?)```", part, re.S)
        assert blocks
        for code in blocks:
            assert code.strip() in pre
    # the test command of the README (what CI runs) is among them
    assert any("pip install -e \".[test]\"" in p and "pytest" in p for p in pre)


def test_index_holds_the_readme_introduction(site):
    readme = README.read_text(encoding="utf-8")
    intro = readme.split("<!-- docs-intro-start -->")[1].split("<!-- docs-intro-end -->")[0]
    page = read_page(site["out"] / "index.html")
    for paragraph in intro.split("\n\n"):
        assert contains_run(words(page.plain), words(paragraph)), paragraph[:80]
    # the README's links to docs/*.md point to the pages built from them
    for target in re.findall(r"\]\(docs/([\w.]+)\.md\)", intro):
        assert f"{target}.html" in page.hrefs


@pytest.mark.parametrize("path", sorted((ROOT / "notebooks").glob("*.py")), ids=lambda p: p.stem)
def test_notebook_page_holds_its_markdown_and_code(site, path):
    nb = jupytext.read(path, fmt="py:percent")
    page = read_page(site["out"] / "notebooks" / f"{path.stem}.html")
    md = [c.source for c in nb.cells if c.cell_type == "markdown"]
    code = [c.source for c in nb.cells if c.cell_type == "code"]
    assert md and code
    title = re.match(r"#\s+(.*)", md[0]).group(1)
    assert words(page.h1[0]) == words(title)
    text = words(page.plain)
    for cell in md:
        assert contains_run(text, words(cell)), cell[:80]
    pre = [p.strip() for p in page.pre]
    for cell in code:
        assert cell.strip() in pre
    assert "without executing it" in page.plain     # execution is off, and the page says so


@pytest.mark.parametrize("name", sorted(p.stem for p in (ROOT / "docs").glob("*.md")
                                        if p.stem not in ("index", "install", "examples",
                                                          "walkthroughs")))
def test_docs_pages_keep_their_tables(site, name):
    source = (ROOT / "docs" / f"{name}.md").read_text(encoding="utf-8")
    page = read_page(site["out"] / f"{name}.html")
    assert page.rows == markdown_table_rows(source)
    title = re.search(r"^# (.*)$", source, re.M).group(1)
    assert " ".join(words(page.h1[0])) == " ".join(words(title))


def test_no_link_to_a_missing_page(site):
    out = site["out"]
    pages = sorted(out.rglob("*.html"))
    assert len(pages) > len(mx.__all__)
    for page in pages:
        for href in read_page(page).hrefs:
            if re.match(r"[a-z]+:", href) or href.startswith("#"):
                continue
            target = (page.parent / href.split("#")[0].split("?")[0]).resolve()
            assert target.exists(), (page.relative_to(out), href)

