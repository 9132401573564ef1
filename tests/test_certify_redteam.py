"""Issue 8, hostile review (red team): each finding rebuilt in code from a genuine
certificate and refused by its own message.

A1 overflow of norms and tolerances to inf; A2 subnormal masses; A3 defective
(Jordan) eigenvalues on the imaginary axis under ``kind="lyapunov"``; B crashes
(deep nesting, non-regular files, bad arguments); D the number of dense vertices.
"""

import dataclasses
import json
import os

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.certify import Certificate, CertificateError, certify, certify_model, verify_file
from momex_opt.certify.certificate import model_hash

ORBIT = mx.Orbit(radius=6800e3)


def _rehash(d):
    d["model_hash"] = model_hash(d["models"] if d["form"] == "dense" else None,
                                 d["modal"] if d["form"] == "modal" else None, d["problem"])
    return d


def _check(d, match):
    with pytest.raises(CertificateError, match=match):
        Certificate.from_dict(json.loads(json.dumps(d))).verify()


def _model_cert():
    """A genuine certificate for a user's own matrices (problem null)."""
    A = np.array([[0.0, 1.0], [-1.0, -1.0]])
    return certify_model(A, np.zeros((2, 1)), np.zeros((1, 2))).to_dict()


def _as_lyapunov(d, A, P, K=None, B=None):
    m = A.shape[0]
    B = np.zeros((m, 1)) if B is None else B
    K = np.zeros((B.shape[1], m)) if K is None else K
    d.update(kind="lyapunov", decay_rate=0.0, P=P.tolist(), K=K.tolist(),
             models=[{"A": A.tolist(), "B": B.tolist()}], problem=None, gains={"type": "matrix"},
             scaling={"t0": 1.0, "d": [1.0] * m}, spectral_abscissa=None, margins={}, stats={})
    return _rehash(d)


def _skew4():
    return np.array([[0, 1, 1, 1], [-1, 0, 1, -1], [-1, -1, 0, 1], [-1, 1, -1, 0]], float)


# ------------------------------------------------------------------ A1: overflow
@pytest.mark.parametrize("c, shift", [(1.2e308, 5e307), (1e306, 1e306), (1.2e308, 1.0)])
def test_a1_model_norms_overflow_refused(c, shift):
    # A = c J + shift I, P = I: eigenvalues shift +- i c sqrt(3), unstable; ||A||, rho
    # and the tolerances overflowed to inf and every comparison against inf passed
    A = c * _skew4() + shift * np.eye(4)
    d = _as_lyapunov(_model_cert(), A, np.eye(4))
    _check(d, r"closed loop 0: entries too large: .* the residual and its tolerances "
              r"would overflow")


def test_a1_exponential_overflow_refused():
    A = 1e306 * _skew4() - np.eye(4)
    d = _as_lyapunov(_model_cert(), A, np.eye(4))
    d.update(kind="exponential", decay_rate=0.1)
    _check(d, r"entries too large")


def _pair():
    return mx.chain_equilibrium([1000.0, 1000.0], [10.0], ORBIT)


@pytest.mark.parametrize("delta", [1e300, 5e307])
def test_a1_formation_velocity_block_overflow_refused(delta):
    eq = _pair()
    d = certify(eq, 1.5 * mx.critical_gain(eq), 2 * eq.n, method="lmi").to_dict()
    K = np.array(d["K"])
    m = K.shape[1]
    vel = [i for i in range(m) if np.any(np.array(d["models"][0]["B"])[i] != 0)]
    assert len(vel) == K.shape[0]
    J = np.array([[0.0, 1.0], [-1.0, 0.0]])
    Kv = 1.2e308 * np.kron(np.eye(K.shape[0] // 2), J) + delta * np.eye(K.shape[0])
    K[:, vel] = Kv
    d.update(kind="lyapunov", decay_rate=0.0, K=K.tolist(), P=np.eye(m).tolist(),
             gains={"type": "matrix"}, spectral_abscissa=None)
    _check(_rehash(d), r"(closed loop 0: entries too large|closed loop .* overflows)")


def test_a1_modal_overflow_refused():
    eq = mx.chain_equilibrium([1000.0] * 5, [10.0] * 4, ORBIT)
    d = certify(eq, 1.5 * mx.critical_gain(eq), 2 * eq.n, method="modal").to_dict()
    n = eq.n
    K = np.array(d["K"])
    K[:, 2:] = 1.3e308 * n * np.array([[1.0, -1.0], [1.0, 1.0]])
    P = np.array(d["P"])
    P[:] = np.diag([1.0, 1.0, 1e-10, 1e-10])
    d.update(kind="lyapunov", decay_rate=0.0, K=K.tolist(), P=P.tolist(),
             gains={"type": "matrix"}, spectral_abscissa=None)
    _check(_rehash(d), r"modal block 0: entries too large")


def test_a1_margins_finite_and_json(tmp_path):
    # a genuine certificate's margins are finite: `momex verify --json` is valid JSON
    c = Certificate.from_dict(_model_cert())
    c.verify()
    json.dumps(c.margins, allow_nan=False)
    assert all(np.isfinite(v) for v in c.margins.values() if isinstance(v, float))


# ------------------------------------------------------------------ A3: Jordan blocks
@pytest.mark.parametrize("beta", [1e-4, 1e-3])
def test_a3_double_integrator_jordan_refused(beta):
    # x1' = x2, x2' = 0 (secular drift) next to an oscillator; P = [[2b^2, -b], [-b, 1]]
    # passes the non-strict LMI within its tolerance with a small growth bound
    A = np.zeros((4, 4))
    A[0, 1] = 1.0
    A[2, 3], A[3, 2] = 1.0, -1.0
    P = np.eye(4)
    P[:2, :2] = [[2 * beta**2, -beta], [-beta, 1.0]]
    d = _as_lyapunov(_model_cert(), A, P)
    _check(d, r"vertex 0: Lyapunov certificate, but the closed loop has a defective "
              r"\(Jordan\) eigenvalue .* on the imaginary axis")


def _relative_drift_cert(beta=1e-4):
    """One satellite, along_track='relative', kd = 0: P built in the Jordan basis of the
    closed loop (the drift chain v1 <- v2 and the oscillator), a Lyapunov file that
    passed the non-strict LMI with a growth bound of ~1e-6 1/s."""
    from momex_opt.certify.api import _problem
    from momex_opt.certify.models import pd_gain_matrix
    eq = mx.Equilibrium([1000.0], [[0, 0, 0]], np.zeros((0, 2), int), [], ORBIT)
    n = eq.n
    A, B = mx.inplane_matrices(eq, 0.0, 0.0)
    kp, kd = np.full(1, 13.5 * n**2), np.zeros(1)
    K = pd_gain_matrix(kp, kd, eq.chains(), eq.masses, "relative")
    dd, t0 = np.array([1, 1, n, n]), 1 / n
    An = t0 * (A + B @ K) * (dd[None, :] / dd[:, None])
    v1 = np.linalg.svd(An)[2][-1]
    v2 = np.linalg.lstsq(An, v1, rcond=None)[0]
    w, V = np.linalg.eig(An)
    k = np.argmax(w.imag)
    T = np.column_stack([v1, v2, V[:, k].real, V[:, k].imag])
    Pj = np.eye(4)
    Pj[:2, :2] = [[2 * beta**2, -beta], [-beta, 1.0]]
    Ti = np.linalg.inv(T)
    Pn = Ti.T @ Pj @ Ti
    P = 0.5 * (Pn + Pn.T) / dd[:, None] / dd[None, :]
    d = _model_cert()
    d.update(kind="lyapunov", decay_rate=0.0, P=P.tolist(), K=K.tolist(),
             models=[{"A": A.tolist(), "B": B.tolist()}], problem=_problem(eq),
             scaling={"t0": t0, "d": dd.tolist()}, spectral_abscissa=None, stats={},
             margins={}, gains={"type": "pd", "kp": kp.tolist(), "kd": kd.tolist(),
                                "along_track": "relative", "chains": [[0]], "masses": [1000.0]})
    return _rehash(d)


def test_a3_relative_law_drift_refused():
    # certify() refuses the relative law (NotCertifiable); verify agrees, by name
    d = _relative_drift_cert()
    _check(d, r"gains.along_track = 'relative': each chain's along-track drift is "
              r"a defective \(Jordan\) zero eigenvalue")
    # the same gain as a plain matrix: the eigenvector test refuses it
    d["gains"] = {"type": "matrix"}
    _check(_rehash(d), r"defective \(Jordan\) eigenvalue")


def test_a3_genuine_lyapunov_kd0_chains_verify():
    for eq in (mx.chain_equilibrium([1000.0] * 3, [10.0] * 2, ORBIT),
               mx.chain_equilibrium([100.0, 5000, 100], [10.0] * 2, ORBIT)):
        for method in ("lmi", "modal"):
            c = certify(eq, 3 * mx.critical_gain(eq), 0.0, method=method)
            assert c.kind == "lyapunov" and c.verify()


# ------------------------------------------------------------------ B: crashes
def _nest(depth):
    x = {}
    for _ in range(depth):
        x = {"a": x}
    return x


@pytest.mark.parametrize("depth", [100, 500, 950])
@pytest.mark.parametrize("field", ["stats", "margins"])
def test_b_deep_nesting_refused(depth, field, tmp_path):
    d = _model_cert()
    d[field] = "DEEP"
    p = tmp_path / "deep.json"
    # the nested text is written out directly: json.dumps of it would itself need a
    # recursion depth near the interpreter's limit (and fails under a tracer)
    p.write_text(json.dumps(d).replace('"DEEP"', '{"a": ' * depth + "{}" + "}" * depth))
    # refused by the schema's depth cap, or (deep enough, under a tracer's deeper stack)
    # by the JSON reader itself: either way a CertificateError naming the nesting
    with pytest.raises(CertificateError,
                       match=rf"({field}: nested more than 32 levels deep|JSON nested too deeply)"):
        verify_file(p)
    # in memory too: verify() and to_dict() must not hit the recursion limit
    c = Certificate.from_dict(_model_cert())
    c.stats = _nest(depth)
    with pytest.raises(CertificateError, match=r"stats: nested more than 32 levels deep"):
        c.verify()
    with pytest.raises(CertificateError, match=r"stats: nested more than 32 levels deep"):
        c.to_dict()


def test_b_nesting_within_limit_verifies():
    d = _model_cert()
    d["stats"] = _nest(30)
    Certificate.from_dict(d).verify()


def test_b_non_regular_files_refused(tmp_path):
    with pytest.raises(CertificateError, match=r"not a regular file \(a device, pipe or socket\)"):
        verify_file("/dev/zero")
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    with pytest.raises(CertificateError, match=r"not a regular file"):   # does not block
        verify_file(fifo)
    with pytest.raises(IsADirectoryError):
        verify_file(tmp_path)
    if os.path.exists("/proc/self/mem"):
        with pytest.raises(OSError):        # a read error: unreadable path
            verify_file("/proc/self/mem")


@pytest.mark.parametrize("name", [__import__("fractions").Fraction(1, 2),
                                  __import__("decimal").Decimal("1"), object(),
                                  np.bool_(True), 1j, 5, True, 1.5, [], 0])
def test_b_certify_name_must_be_str(name):
    eq = _pair()
    with pytest.raises(mx.InputError, match=r"name = .*: must be a str or None") as e:
        certify(eq, 1.5 * mx.critical_gain(eq), eq.n, name=name)
    assert e.value.field == "name"


@pytest.mark.parametrize("kw, field", [({"kp": 1e308}, "kp"), ({"kd": 1e308}, "kd"),
                                       ({"kp": 1e308, "method": "lmi"}, "kp")])
def test_b_certify_huge_gains_refused(kw, field):
    eq = _pair()
    args = {"kp": 1.5 * mx.critical_gain(eq), "kd": eq.n, **kw}
    with pytest.raises(mx.InputError, match=rf"{field} = 1e\+308: above 1e\+100") as e:
        certify(eq, **args)
    assert e.value.field == field


def test_b_certify_model_empty_tiny_bool():
    with pytest.raises(mx.InputError, match=r"A has shape \(0, 0\): an empty model"):
        certify_model(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)))
    A = np.array([[0.0, 1.0], [-1.0, -1.0]])
    B, K = np.array([[0.0], [1.0]]), np.zeros((1, 2))
    with pytest.raises(mx.NotCertifiable, match=r"the numbers of the model defeat the "
                                                r"numerical linear algebra"):
        certify_model(A * 5e-324, B, K)
    back = certify_model(A * 5e-324, B, K, check=False)
    assert not back.success and back.status == "not_certifiable"
    for args, name in (((A > 0, B, K), "A"), ((A, B > 0, K), "B"), ((A, B, K > 0), "K")):
        with pytest.raises(mx.InputError, match=rf"(?s){name} = .*must be real numbers, not "
                                                r"booleans"):
            certify_model(*args)


# ------------------------------------------------------------------ D: vertex count
def _many_vertices(nv):
    d = _model_cert()
    d["models"] = d["models"] * nv
    return _rehash(d)


def test_d_vertex_count_limit(tmp_path):
    d = _many_vertices(100_000)
    p = tmp_path / "nv.json"
    p.write_text(json.dumps(d))
    with pytest.raises(CertificateError, match=r"models has 100000 vertices: above the limit "
                                               r"of 1000 \(raise max_vertices"):
        verify_file(p)
    small = _many_vertices(50)
    Certificate.from_dict(small).verify()
    with pytest.raises(CertificateError, match=r"models has 50 vertices: above the limit of 10"):
        Certificate.from_dict(small, max_vertices=10)
    with pytest.raises(CertificateError, match=r"models has 50 vertices"):
        Certificate.from_dict(small).verify(max_vertices=10)
    with pytest.raises(CertificateError, match=r"models: 50 vertices of 2 states and 1 inputs "
                                               r"are 300 entries of A and B, above the limit "
                                               r"of 299 \(raise max_vertex_entries"):
        Certificate.from_dict(small).verify(max_vertex_entries=299)
    p2 = tmp_path / "small.json"
    p2.write_text(json.dumps(small))
    verify_file(p2, max_vertices=50, max_vertex_entries=300)


# ------------------------------------------------------------------ A2: subnormal masses
@pytest.mark.parametrize("method", ["lmi", "modal"])
def test_a2_subnormal_masses_refused(method, tmp_path):
    # 'momex certify' on 2 satellites of 1e-320 kg wrote a VALID file whose coupling had
    # underflowed (claimed decay above the true one); the rebuild now refuses the masses
    eq = _pair()
    d = certify(eq, 13.5 * eq.n**2, 1e-3, method=method).to_dict()
    d["problem"]["masses_kg"] = [1e-320, 1e-320]
    d["problem"]["alpha_N"] = [0.0]
    if method == "modal":
        d["modal"]["masses"] = [1e-320, 1e-320]
    p = tmp_path / "tiny.json"
    p.write_text(json.dumps(_rehash(d)))
    with pytest.raises(CertificateError, match=r"problem: not an equilibrium: masses\[0\] = "
                                               r"1e-320 kg: its force scale .* underflow"):
        verify_file(p)


def test_a2_subnormal_masses_robust_vertex_refused():
    eqs = [_pair(), mx.chain_equilibrium([1100.0, 1000.0], [10.0], ORBIT)]
    d = mx.certify_robust(eqs, 1.5 * max(map(mx.critical_gain, eqs)), 2 * eqs[0].n).to_dict()
    d["problem"]["vertices"][1]["masses_kg"] = [1e-320, 1000.0]
    _check(_rehash(d), r"problem.vertices\[1\]: not an equilibrium: masses\[0\] = 1e-320 kg")


def test_a3_semisimple_repeated_eigenvalues_verify():
    # two identical pairs side by side: every eigenvalue is double (and on the axis with
    # kd = 0) but semisimple; the eigenvector test must let it through
    parts = [mx.chain_equilibrium([1000.0, 1000.0], [10.0], ORBIT, y=30.0 * k)
             for k in range(2)]
    eq = mx.combine_equilibria(parts)
    for method in ("lmi", "modal"):
        c = certify(eq, 3 * mx.critical_gain(eq), 0.0, method=method)
        assert c.kind == "lyapunov" and c.verify()
    # and an open-loop model with a semisimple double zero: A = 0 (x' = 0, bounded)
    d = _as_lyapunov(_model_cert(), np.zeros((2, 2)), np.eye(2))
    Certificate.from_dict(d).verify()


def test_lone_satellite_modal_certificate_verifies():
    # found on the way: one satellite (no links) made the modal rebuild compare links of
    # shape (0,) with the file's (0, 2) and refuse a genuine certificate
    eq = mx.chain_equilibrium([1000.0], [], ORBIT)
    for kd in (0.0, 2 * eq.n):
        c = certify(eq, 10 * eq.n**2, kd, method="modal")
        assert c.verify() and c.kind == ("lyapunov" if kd == 0 else "exponential")


def test_in_memory_non_json_field_refused_by_verify_and_save(tmp_path):
    # second hostile review: a set placed in stats passed verify() and crashed save()
    # with a TypeError; verify() now refuses what a JSON file could not hold
    orbit = mx.Orbit(radius=6800e3)
    eq = mx.chain_equilibrium([1000.0] * 3, [10.0, 10.0], orbit)
    c = mx.certify(eq, kp=1.5 * mx.critical_gain(eq), kd=orbit.n)
    bad = dataclasses.replace(c, stats={"a": {1, 2}})
    with pytest.raises(CertificateError, match=r"a set in a certificate field"):
        bad.verify()
    with pytest.raises(CertificateError, match=r"a set in a certificate field"):
        bad.save(tmp_path / "c.json")
    assert not (tmp_path / "c.json").exists()
