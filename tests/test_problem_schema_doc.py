"""docs/problem_files.md lists exactly the keys, types and defaults the loader has.

The page's key tables (each after a ``<!-- keys: TABLE -->`` marker) are parsed and
compared with the loader's own schema constants (momex_opt.problems TOP_FIELDS ...
CONTROLLER_FIELDS, DEFAULTS, DEFAULT_RULES); then small files leaving every optional key
out are loaded, to check that those constants are what the loader really uses.
"""

from pathlib import Path
import re
import tomllib

import numpy as np
import pytest

from momex_opt import problems as pr

DOC = Path(__file__).resolve().parents[1] / "docs" / "problem_files.md"

#: loader kind -> the page's word for it
TYPE_WORDS = {"str": "string", "float": "number", "int": "integer", "bool": "boolean",
              "floats": "array of numbers", "ints": "array of integers",
              "floats2": "array of arrays of numbers", "ints2": "array of arrays of integers",
              "floats_or_float": "number or array of numbers", "table": "table",
              "tables": "array of tables"}


def doc_tables():
    """{marker: [row dict]} of every key table of the page."""
    lines = DOC.read_text(encoding="utf-8").splitlines()
    out = {}
    for k, line in enumerate(lines):
        m = re.fullmatch(r"<!-- keys: (\S+) -->", line.strip())
        if not m:
            continue
        head = [c.strip() for c in lines[k + 1].strip().strip("|").split("|")]
        assert head == ["key", "type", "required", "unit", "default", "meaning"], m[1]
        rows = []
        for row in lines[k + 3:]:
            if not row.startswith("|"):
                break
            cells = [c.strip() for c in row.strip().strip("|").split("|")]
            rows.append(dict(zip(head, cells)))
        assert m[1] not in out, f"marker {m[1]} twice"
        out[m[1]] = rows
    return out


def specs():
    """{marker: (spec, dotted prefix of DEFAULTS keys)} from the loader's constants."""
    out = {"top": (pr.TOP_FIELDS, ""), "orbit": (pr.ORBIT_FIELDS, "orbit."),
           "perturbation": (pr.PERTURBATION_FIELDS, "perturbation."),
           "control": (pr.CONTROL_FIELDS, "control."),
           "reconfiguration": (pr.RECONFIG_FIELDS, "reconfiguration."),
           "formation.chains[]": (pr.CHAIN_TABLE_FIELDS, "formation.chains[].")}
    out.update({f"formation.{k}": (v, f"formation.{k}.") for k, v in pr.FORMATION_FIELDS.items()})
    out.update({f"controller.{k}": (v, f"controller.{k}.")
                for k, v in pr.CONTROLLER_FIELDS.items()})
    return out


def test_page_has_a_table_for_every_table_and_kind_of_the_loader():
    assert set(doc_tables()) == set(specs())


@pytest.mark.parametrize("marker", sorted(specs()))
def test_table_matches_the_loader(marker):
    spec, prefix = specs()[marker]
    rows = doc_tables()[marker]
    keys = [r["key"].strip("`") for r in rows]
    assert len(keys) == len(set(keys)), f"{marker}: a key listed twice"
    assert set(keys) == set(spec), f"{marker}: page {sorted(keys)} vs loader {sorted(spec)}"
    for r in rows:
        key = r["key"].strip("`")
        required, kind = spec[key]
        dotted = prefix + key
        assert r["type"] == TYPE_WORDS[kind], dotted
        assert (r["required"] == "yes") == required, dotted
        assert r["required"] in ("yes", "no", "one of"), dotted
        assert r["unit"] and r["meaning"], f"{dotted}: unit and meaning must be filled in"
        cell = r["default"]
        if dotted in pr.DEFAULTS:
            m = re.fullmatch(r"`(.+)`", cell)
            assert m, f"{dotted}: default should be the TOML value of {pr.DEFAULTS[dotted]!r}"
            value = tomllib.loads(f"v = {m[1]}")["v"]
            assert value == pr.DEFAULTS[dotted] and type(value) is type(pr.DEFAULTS[dotted]), \
                dotted
        elif dotted in pr.DEFAULT_RULES:
            assert cell == f"*{pr.DEFAULT_RULES[dotted]}*", dotted
        else:
            assert cell == "—", f"{dotted}: the loader has no default, the page says {cell}"
            assert required or r["required"] == "one of" or kind == "table", \
                f"{dotted}: optional without a default must say why"


def test_every_default_of_the_loader_is_on_the_page():
    documented = {prefix + r["key"].strip("`") for marker, (_, prefix) in specs().items()
                  for r in doc_tables()[marker]}
    assert set(pr.DEFAULTS) <= documented
    assert set(pr.DEFAULT_RULES) <= documented


def test_page_lists_the_kinds_and_links_the_reconfiguration_files():
    text = DOC.read_text(encoding="utf-8")
    for k in pr.FORMATION_FIELDS:
        assert f"`{k}`" in text
    assert "(reconfiguration_files.md)" in text
    assert (DOC.parent / "reconfiguration_files.md").is_file()


# --- the constants are what the loader uses -------------------------------------------
def _load(tmp_path, body):
    f = tmp_path / "p.toml"
    f.write_text('source = "test"\n[orbit]\nradius = 6800e3\n' + body, encoding="utf-8")
    return pr.load_problem(f)


def test_left_out_keys_take_the_documented_defaults(tmp_path):
    p = _load(tmp_path, '[formation]\nkind = "chain"\nmasses = [1000.0, 100.0]\n'
              'separations = [110.0]\n[control]\nkp_n2 = [4.01]\n'
              '[reconfiguration]\nz1_final = 20.0\ndamping = 0.5\n')
    assert p.title == "p"                                    # the file stem
    assert np.all(p.equilibrium.positions[:, 1] == pr.DEFAULTS["formation.chain.y"])
    assert p.kd == pr.DEFAULTS["control.kd"]
    assert p.along_track == pr.DEFAULTS["control.along_track"]
    assert p.reconfiguration["start_orbits"] == pr.DEFAULTS["reconfiguration.start_orbits"]
    assert p.controller is None and p.perturbation is None


def test_mpc_defaults_fill_a_bare_table(tmp_path):
    p = _load(tmp_path, '[formation]\nkind = "chain"\nmasses = [1000.0, 100.0]\n'
              'separations = [110.0]\n[controller]\nkind = "mpc"\n')
    for k, v in p.controller.items():
        if k == "kind":
            continue
        dotted = f"controller.mpc.{k}"
        if dotted in pr.DEFAULTS:
            assert v == pr.DEFAULTS[dotted], dotted
        else:
            assert v is None and dotted in pr.DEFAULT_RULES, dotted
    assert set(p.controller) - {"kind"} == set(pr.CONTROLLER_FIELDS["mpc"])


def test_formation_defaults_are_the_library_defaults():
    # the loader's defaults for chain y and positions clearance are those of the
    # functions it calls (momex_opt.formation), so a file and a Python call agree
    import inspect

    from momex_opt import formation
    sig = lambda f, k: inspect.signature(f).parameters[k].default
    assert sig(formation.chain_equilibrium, "y") == pr.DEFAULTS["formation.chain.y"]
    assert sig(formation.chain_equilibrium_from_positions, "y") == \
        pr.DEFAULTS["formation.chain.y"]
    assert sig(formation.solve_equilibrium, "clearance") == \
        pr.DEFAULTS["formation.positions.clearance"]
