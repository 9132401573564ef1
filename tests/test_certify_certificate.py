"""Certificates just above / refused just below the exact critical gain; verify(); tampering.

Reference values: the exact critical gain ``critical_gain`` (foundation issue,
lambda_max(G) + 3 n^2, proven by Routh-Hurwitz in momex_opt.stability and checked there
against dense eigenvalues) and the paper's bounds Eq. (32) (4 n^2, any pair), Eq. (37)
(6 n^2, three equal craft, equal spacing) and Eq. (38) ((3 + N(N-1)/2) n^2, equal
chains), which equal it in those cases. A relative step of 1e-2 either side is far
outside the round-off of either side (the eigenvalues are computed to ~1e-15 relative).
"""

import dataclasses
import json

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.certify import (Certificate, CertificateError, NotCertifiable, certify,
                               full_gain)

STEP = 1e-2


def _cases(leo):
    return {
        # Eq. (45): m = 1000, 100 kg, z = 10, -100 m (Sec. V)
        "two_craft_eq45": mx.chain_equilibrium_from_positions([1000.0, 100.0], [10.0, -100.0],
                                                              leo, y=10.0),
        # Eq. (35)-(37): three equal masses, equal spacing
        "three_equal": mx.chain_equilibrium([500.0] * 3, [10.0, 10.0], leo),
        # Eq. (47): five equal craft, 10 m apart
        "five_craft_eq47": mx.chain_equilibrium_from_positions(
            [1000.0] * 5, [20.0, 10.0, 0.0, -10.0, -20.0], leo, y=10.0),
        # unequal masses and spacings (no closed form; exact reference is critical_gain)
        "unequal4": mx.chain_equilibrium([300.0, 1200.0, 80.0, 500.0], [7.0, 22.0, 13.0], leo),
    }


@pytest.fixture(params=["two_craft_eq45", "three_equal", "five_craft_eq47", "unequal4"])
def case(request, leo):
    return request.param, _cases(leo)[request.param]


def test_paper_bounds_equal_critical_gain(leo):
    c = _cases(leo)
    n = leo.n
    assert mx.critical_gain(c["two_craft_eq45"]) == pytest.approx(mx.two_craft_gain_bound(n),
                                                                  rel=1e-12)   # Eq. (32)
    assert mx.critical_gain(c["three_equal"]) == pytest.approx(mx.three_craft_gain_bound(n),
                                                               rel=1e-12)      # Eq. (37)
    assert mx.critical_gain(c["five_craft_eq47"]) == pytest.approx(mx.paper_gain_bound(5, n),
                                                                   rel=1e-12)  # Eq. (38)


@pytest.mark.parametrize("method", ["modal", "lmi"])
@pytest.mark.parametrize("kd_n", [1.0, 0.0])
def test_found_above_refused_below(case, method, kd_n):
    name, eq = case
    n = eq.n
    kc = mx.critical_gain(eq)
    kd = kd_n * n
    cert = certify(eq, kc * (1 + STEP), kd, method=method)
    assert cert.verify() is True
    assert cert.success and cert.status == "optimal"
    if kd > 0:
        assert cert.kind == "exponential"
        # certified rate is below the spectral bound and close to it (search fractions)
        assert 0 < cert.decay_rate <= -cert.spectral_abscissa
        assert cert.decay_rate >= 0.5 * -cert.spectral_abscissa
    else:
        assert cert.kind == "lyapunov" and cert.decay_rate == 0.0
        assert "Lyapunov" in cert.message and "no decay rate" in cert.message
    with pytest.raises(NotCertifiable, match="spectral abscissa") as err:
        certify(eq, kc * (1 - STEP), kd, method=method)
    assert err.value.result is not None and not err.value.result.success


def test_kd_zero_gyroscopic_window_is_lyapunov(leo):
    # module docstring of momex_opt.stability: the equal five-craft chain of Eq. (47) is
    # Lyapunov stable for kp in (159/16, 10) n^2 as well; take the window's midpoint
    eq = _cases(leo)["five_craft_eq47"]
    lo, hi = mx.stable_gains(eq, kd=0.0)[0]
    cert = certify(eq, 0.5 * (lo + hi), 0.0)
    assert cert.kind == "lyapunov" and cert.verify()
    assert cert.margins["growth_bound"] < 1e-6 * eq.n


def test_per_satellite_gains_dense(leo):
    eq = _cases(leo)["unequal4"]
    kc = mx.critical_gain(eq)
    kp = kc * np.array([1.2, 1.5, 1.3, 1.1])
    cert = certify(eq, kp, [eq.n, 2 * eq.n, eq.n, 3 * eq.n])
    assert cert.form == "dense" and cert.verify()
    A, _ = mx.inplane_matrices(eq, kp, [eq.n, 2 * eq.n, eq.n, 3 * eq.n])
    np.testing.assert_allclose(cert.closed_loops()[0], A, rtol=0, atol=1e-15)


def test_modal_and_dense_agree(leo):
    eq = _cases(leo)["five_craft_eq47"]
    kc = mx.critical_gain(eq)
    cm = certify(eq, 1.3 * kc, eq.n, method="modal")
    cl = certify(eq, 1.3 * kc, eq.n, method="lmi")
    assert cm.spectral_abscissa == pytest.approx(cl.spectral_abscissa, rel=1e-8)
    # the assembled modal P is a valid dense certificate of the full model
    A, B = mx.inplane_matrices(eq)
    dense = dataclasses.replace(cl, P=cm.dense_P(), decay_rate=cm.decay_rate, K=full_gain(cm))
    assert dense.verify()


def test_save_load_roundtrip(tmp_path, leo):
    eq = _cases(leo)["three_equal"]
    for method in ("modal", "lmi"):
        cert = certify(eq, 1.5 * mx.critical_gain(eq), eq.n, method=method)
        path = cert.save(tmp_path / f"{method}.json")
        back = Certificate.load(path)
        assert back.verify()
        np.testing.assert_array_equal(back.P, cert.P)
        assert back.model_hash == cert.model_hash and back.decay_rate == cert.decay_rate
        with pytest.raises(FileExistsError):
            cert.save(path)


def _tamper(cert, tmp_path, edit, name):
    data = cert.to_dict()
    edit(data)
    p = tmp_path / name
    p.write_text(json.dumps(data))
    return Certificate.load(p)


@pytest.mark.parametrize("method", ["modal", "lmi"])
def test_tampered_certificates_fail(tmp_path, leo, method):
    eq = _cases(leo)["five_craft_eq47"]
    cert = certify(eq, 1.2 * mx.critical_gain(eq), eq.n, method=method)
    cert.verify()

    def neg_P(d):
        P = np.array(d["P"])
        P[..., 0, 0] *= -1 if P.ndim == 2 else 1
        if P.ndim == 3:
            P[0] = -P[0]
        d["P"] = P.tolist()

    def kp_down(d):
        d["gains"]["kp"] = [v * 0.5 for v in d["gains"]["kp"]]

    def K_and_kp_down(d):    # consistent gains, below the critical gain
        d["gains"]["kp"] = [v * 0.5 for v in d["gains"]["kp"]]
        K = np.array(d["K"])
        if K.shape == (2, 4):
            K[0, 0] *= 0.5
            K[1, 1] *= 0.5
        else:
            N = K.shape[0] // 2
            K[:, :2 * N] *= 0.5
        d["K"] = K.tolist()

    def rate_up(d):
        d["decay_rate"] = d["decay_rate"] * 1.5

    def model_changed(d):
        if d["form"] == "modal":
            d["modal"]["masses"][0] *= 2
        else:
            A = np.array(d["models"][0]["A"])
            A[-1, 0] += 1e-6
            d["models"][0]["A"] = A.tolist()

    def inaccurate(d):
        d["status"] = "optimal_inaccurate"

    for edit, match in ((neg_P, "positive definite|not negative definite"),
                        (kp_down, "do not match"),
                        (K_and_kp_down, "not negative definite|Lyapunov"),
                        (rate_up, "not negative definite"),
                        (model_changed, "hash"),
                        (inaccurate, "optimal_inaccurate")):
        bad = _tamper(cert, tmp_path, edit, f"{method}-{edit.__name__}.json")
        with pytest.raises(CertificateError, match=match):
            bad.verify()


def test_small_P_perturbation_keeps_or_fails_consistently(leo):
    """verify() is a re-check, not a rubber stamp: a P that is not a Lyapunov matrix fails."""
    eq = _cases(leo)["two_craft_eq45"]
    cert = certify(eq, 1.05 * mx.critical_gain(eq), eq.n, method="lmi")
    m = cert.P.shape[0]
    rng = np.random.default_rng(0)
    E = rng.standard_normal((m, m))
    bad = dataclasses.replace(cert, P=cert.P + 10 * np.abs(cert.P).max() * (E + E.T))
    with pytest.raises(CertificateError):
        bad.verify()


def test_load_rejects_garbage(tmp_path):
    p = tmp_path / "x.json"
    p.write_text("[1, 2]")
    with pytest.raises(CertificateError, match="not a certificate"):
        Certificate.load(p)
    p.write_text(json.dumps({"format": "other"}))
    with pytest.raises(CertificateError, match="format"):
        Certificate.load(p)
