"""Issue 8, unchecked fields and crashes: every bad file is a CertificateError naming the field.

Each case edits one field of a genuine certificate (or the file's bytes) and asserts the
message. On main (c625d08) 27 of the 40 files verified VALID (the unchecked fields, gains
{} or null, string masses, the NaN/Infinity/1e400/huge-integer texts), 6 raised
AttributeError, ValueError, OverflowError, TypeError or RecursionError, and 7 were
already refused (pinned here by their new messages). The genuine files verify.
"""

import json

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.certify import CertificateError, certify, verify_file
from momex_opt.certify.certificate import model_hash

ORBIT = mx.Orbit(radius=6800e3)


@pytest.fixture(scope="module")
def genuine():
    eq = mx.chain_equilibrium([1000.0] * 5, [10.0] * 4, ORBIT)
    kp = 1.5 * mx.critical_gain(eq)
    out = {m: certify(eq, kp, 2 * eq.n, method=m).to_dict() for m in ("modal", "lmi")}
    out["lyapunov"] = certify(eq, kp, 0.0, method="lmi").to_dict()
    return out


def _rehash(d):
    d["model_hash"] = model_hash(d["models"] if d["form"] == "dense" else None,
                                 d["modal"] if d["form"] == "modal" else None, d["problem"])


def _set(path, value, rehash=False):
    def edit(d):
        *head, last = path
        for k in head:
            d = d[k]
        d[last] = value(d[last]) if callable(value) else value
    edit.rehash = rehash
    return edit


def _refused(tmp_path, data, match):
    f = tmp_path / "bad.json"
    f.write_text(data if isinstance(data, str) else json.dumps(data))
    with pytest.raises(CertificateError, match=match):
        verify_file(f)


# (route, edit, message) -- one field each
FIELDS = [
    ("modal", _set(["spectral_abscissa"], lambda v: 0.5 * v),
     r"spectral_abscissa = .* 1/s: the closed loop's is .* \(rule: within 1e-09 x"),
    ("lmi", _set(["spectral_abscissa"], lambda v: 2.0 * v),
     r"spectral_abscissa = .* 1/s: the closed loop's is"),
    ("modal", _set(["success"], "yes"), r"success = 'yes': must be true or false"),
    ("modal", _set(["success"], 1), r"success = 1: must be true or false"),
    ("lmi", _set(["iterations"], "12"), r"iterations = '12': must be an integer"),
    ("lmi", _set(["iterations"], -1), r"iterations = -1: must be an integer in \[0,"),
    ("modal", _set(["solver"], 12), r"solver = 12: must be a string"),
    ("modal", _set(["stats"], []), r"stats = \[\]: must be a JSON object"),
    ("modal", _set(["problem", "nsats"], 4, True),
     r"problem.nsats = 4: the certificate has 5 satellites"),
    ("lmi", _set(["problem", "nsats"], True, True),
     r"problem.nsats = True: must be an integer"),
    ("modal", _set(["problem", "exchange_rate_uN_per_kg_per_m"], lambda v: 2 * v, True),
     r"problem.exchange_rate_uN_per_kg_per_m = .*: must be n\^2"),
    ("lmi", _set(["problem", "orbit_radius_m"], lambda v: 1.01 * v, True),
     r"problem.mean_motion_rad_s = .*: an Earth orbit of radius .* has n = "),
    ("modal", _set(["models"], [{"A": [[0.0]], "B": [[0.0]]}], True),
     r"models: a modal certificate carries no dense models"),
    ("lmi", _set(["modal"], {"n": 1.0}, True),
     r"modal: a dense certificate carries no modal data"),
    ("modal", _set(["problem"], "five", True),
     r"problem = 'five': must be null, a formation or"),
    ("lmi", _set(["problem"], [], True), r"problem = \[\]: must be null, a formation or"),
    # crashes before: KeyError, AttributeError, TypeError, IndexError, OverflowError
    ("modal", _set(["gains"], {}), r"gains = \{\}: must be an object with type 'pd' or"),
    ("lmi", _set(["gains"], None), r"gains = None: must be an object with type"),
    ("lmi", _set(["gains"], ["pd"]), r"gains = \['pd'\]: must be an object with type"),
    ("modal", _set(["gains", "kp"], []), r"gains.kp has 0 values: one per satellite \(5\)"),
    ("lmi", _set(["gains", "kd"], [1.0]), r"gains.kd has shape \(1,\): expected \(5,\)"),
    ("lmi", _set(["scaling"], []), r"scaling = \[\]: must be a JSON object"),
    ("modal", _set(["modal"], None, True), r"modal = None: must be a JSON object"),
    ("lmi", _set(["models"], [[1.0]], True), r"models\[0\] = \[1.0\]: must be a JSON object"),
    ("modal", _set(["problem", "links"], [[0, 9], [1, 2], [2, 3], [3, 4]], True),
     r"problem.links: links must be pairs of distinct satellite indices 0..4"),
    ("modal", _set(["modal", "links"], [[0, 1], [1, 2], [2, 3], [3, 4.0]], True),
     r"modal.links: links must be pairs of distinct satellite indices 0..4 \(JSON integers\)"),
    ("lmi", _set(["problem", "orbit_radius_m"], 1e300, True),
     r"problem.orbit_radius_m = 1e\+300: must be finite and in \(6\.37814e\+06, 1\.5e\+09\]"),
    ("modal", _set(["modal", "n"], 1e300, True), r"modal.n = 1e\+300: must be finite and in"),
    ("modal", _set(["decay_rate"], None), r"decay_rate = None: must be a JSON number"),
    ("modal", _set(["modal", "masses"], lambda v: [str(v[0])] + v[1:], True),
     r"modal.masses: must be a rectangular 1-dimensional list of JSON numbers"),
    ("lmi", _set(["K"], None), r"K = None: must be a list of numbers"),
    ("modal", _set(["P"], lambda v: v[:4]), r"P has shape \(4, 4, 4\): expected \(5, 4, 4\)"),
    ("lyapunov", _set(["gains", "chains"], [[0, 1, 2, 3, 9]]),
     r"gains: chains and masses belong to along_track = 'relative' only"),
]


@pytest.mark.parametrize("route, edit, match", FIELDS,
                         ids=[f"{r}-{i}" for i, (r, _, _) in enumerate(FIELDS)])
def test_bad_field_is_refused_by_name(genuine, tmp_path, route, edit, match):
    d = json.loads(json.dumps(genuine[route]))
    edit(d)
    if edit.rehash:
        _rehash(d)
    _refused(tmp_path, d, match)


def test_relative_chain_index_out_of_range(genuine, tmp_path):
    d = json.loads(json.dumps(genuine["lyapunov"]))
    d["gains"].update(along_track="relative", chains=[[0, 1, 2, 3, 9]],
                      masses=[1000.0] * 5)
    _refused(tmp_path, d, r"gains.chains = \[\[0, 1, 2, 3, 9\]\]: must be the formation's "
                          r"chains \[\[0, 1, 2, 3, 4\]\]")


# file-level: the bytes themselves
def _text_cases(d):
    text = json.dumps(d)
    it = f'"iterations": {json.dumps(d["iterations"])}'
    return [
        (text.replace('"stats": {', '"stats": {"x": NaN, ', 1), r"NaN in the file"),
        (text.replace('"stats": {', '"stats": {"x": -Infinity, ', 1), r"-Infinity in the file"),
        (text.replace('"stats": {', '"stats": {"x": 1e400, ', 1),
         r"number 1e400 overflows a double"),
        (text.replace(it, '"iterations": ' + "9" * 400), r"integer with 400 digits"),
        (text.replace(it, '"iterations": ' + "9" * 4300), r"integer with 4300 digits"),
        (text.replace('"stats": {', '"stats": {"x": ' + "[" * 100000 + "]" * 100000 + ", ", 1),
         r"JSON nested too deeply"),
        (text.replace('"kind"', '"kind": "lyapunov", "kind"', 1), r"duplicate key 'kind'"),
    ]


@pytest.mark.parametrize("k", range(7))
def test_bad_text_is_refused(genuine, tmp_path, k):
    text, match = _text_cases(genuine["lmi"])[k]
    _refused(tmp_path, text, match)


def test_non_utf8_and_unreadable_paths(genuine, tmp_path):
    f = tmp_path / "latin1.json"
    f.write_bytes(json.dumps(genuine["modal"]).replace('"message": "', '"message": "\xe9')
                  .encode("latin-1"))
    with pytest.raises(CertificateError, match="not UTF-8 text"):
        verify_file(f)
    with pytest.raises(FileNotFoundError):
        verify_file(tmp_path / "missing.json")
    with pytest.raises(IsADirectoryError):
        verify_file(tmp_path)


def test_size_limits_are_checked_before_building(genuine, tmp_path):
    f = tmp_path / "ok.json"
    f.write_text(json.dumps(genuine["lmi"]))
    with pytest.raises(CertificateError, match=r"P has 20 states: above the limit of 10"):
        verify_file(f, max_dense_states=10)
    with pytest.raises(CertificateError, match=r"bytes, above the limit of 100"):
        verify_file(f, max_bytes=100)
    g = tmp_path / "modal.json"
    g.write_text(json.dumps(genuine["modal"]))
    with pytest.raises(CertificateError, match=r"modal.masses has 5 satellites: above the "
                                               r"limit of 4"):
        verify_file(g, max_modal_sats=4)


@pytest.mark.parametrize("route", ["modal", "lmi", "lyapunov"])
def test_genuine_files_verify_and_summarize(genuine, tmp_path, route):
    f = tmp_path / f"{route}.json"
    f.write_text(json.dumps(genuine[route]))
    cert = verify_file(f)
    text = cert.summary()
    assert text.startswith(f"{cert.kind} certificate ({cert.form}, 20 states)")
    assert f"spectral abscissa {cert.spectral_abscissa:.6g} 1/s" in text
    assert "(informational)" in text
    # margins come from this verify, not from the file
    assert cert.margins["min_eig_P"] > 0
    if route == "lyapunov":
        assert 0 <= cert.margins["growth_bound"] <= 1e-3 * 4 * ORBIT.n
    else:
        assert cert.margins["residual_margin"] > 0
    # the recorded abscissa is the dense eigenvalues' of the stored formation's loop
    eq = mx.chain_equilibrium([1000.0] * 5, [10.0] * 4, ORBIT)
    kp = 1.5 * mx.critical_gain(eq)
    A, _ = mx.inplane_matrices(eq, kp, 0.0 if route == "lyapunov" else 2 * eq.n)
    alpha = np.linalg.eigvals(A).real.max()
    assert abs(cert.spectral_abscissa - alpha) <= 1e-9 * np.abs(np.linalg.eigvals(A)).max()


def test_format_1_files_are_refused_clearly(genuine, tmp_path):
    d = json.loads(json.dumps(genuine["modal"]))
    assert d["format"] == "momex_opt.certificate/2"
    d["format"] = "momex_opt.certificate/1"
    _refused(tmp_path, d, r"format = 'momex_opt.certificate/1': files of this version .* "
                          r"issue a new certificate")
