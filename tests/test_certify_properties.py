"""Property tests (hypothesis): genuine certificates verify; a single-field perturbation
is either refused with a CertificateError or says nothing false.

"Nothing false" is judged independently of verify(): the model the file names (the
stored formation's in-plane model when ``problem`` is set, else the stored matrices)
closed with the file's K has dense eigenvalues with max Re <= -decay_rate
(exponential; a tolerance of 1e-9 x spectral radius for eigenvalue rounding) or <= that
tolerance (Lyapunov), and PD gains rebuild K.
"""

import json

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.certify import Certificate, CertificateError, certify, full_gain

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings, strategies as st  # noqa: E402

ORBIT = mx.Orbit(radius=6800e3)
SETTINGS = dict(deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def _chain(N, ratio):
    masses = [1000.0 * ratio ** (i % 2) for i in range(N)]
    return mx.chain_equilibrium(masses, [10.0] * (N - 1), ORBIT)


def _genuine(N, ratio, factor, kd_n, method):
    eq = _chain(N, ratio)
    return eq, certify(eq, factor * mx.critical_gain(eq), kd_n * eq.n, method=method,
                       solver="BARTELS_STEWART" if method == "lmi" and kd_n > 0 else None)


cases = st.tuples(st.integers(2, 4), st.sampled_from([1.0, 3.0]), st.floats(1.1, 3.0),
                  st.sampled_from([0.5, 1.0, 2.0]), st.sampled_from(["modal", "lmi"]))


@settings(max_examples=12, **SETTINGS)
@given(cases)
def test_random_genuine_certificates_verify(case):
    eq, cert = _genuine(*case)
    back = Certificate.from_dict(json.loads(json.dumps(cert.to_dict())))
    assert back.verify()
    A = mx.inplane_matrices(eq, case[2] * mx.critical_gain(eq), case[3] * eq.n)[0]
    assert back.decay_rate < -np.linalg.eigvals(A).real.max()


_POOL = {}


def _pool(key):
    if key not in _POOL:
        N, method, kd_n = key
        _POOL[key] = _genuine(N, 3.0, 1.5, kd_n, method)[1].to_dict()
    return _POOL[key]


def _leaves(o, path=()):
    if isinstance(o, dict):
        for k, v in o.items():
            yield from _leaves(v, path + (k,))
    elif isinstance(o, list) and o:
        for i, v in enumerate(o):
            yield from _leaves(v, path + (i,))
    else:
        yield path


def _truthful(d):
    """Independent check of what an accepted file claims (see module docstring)."""
    c = Certificate.from_dict(d)
    K = full_gain(c)
    pr = d["problem"]
    if pr:
        q = pr["vertices"] if "vertices" in pr else [pr]
        eqs = [mx.Equilibrium(masses=f["masses_kg"], positions=f["positions_m"],
                              links=f["links"], alpha=f["alpha_N"],
                              orbit=mx.Orbit(radius=f["orbit_radius_m"])) for f in q]
        loops = [A + B @ K for A, B in (mx.inplane_matrices(e, 0.0, 0.0) for e in eqs)]
    else:
        loops = [np.asarray(v["A"]) + np.asarray(v["B"]) @ K for v in d["models"]]
    eig = np.concatenate([np.linalg.eigvals(A) for A in loops])
    tol = 1e-9 * np.abs(eig).max()
    bound = -c.decay_rate if c.kind == "exponential" else 0.0
    return eig.real.max() <= bound + tol


values = st.one_of(st.none(), st.booleans(), st.integers(-3, 10**6), st.text(max_size=5),
                   st.floats(allow_nan=False, allow_infinity=False), st.just([]),
                   st.just({}), st.just([[1.0]]))


@settings(max_examples=150, **SETTINGS)
@given(key=st.sampled_from([(3, "modal", 1.0), (3, "lmi", 1.0), (2, "lmi", 0.0),
                            (2, "modal", 0.0)]),
       pick=st.integers(0, 10**9), how=st.sampled_from(["scale", "replace", "drop"]),
       factor=st.sampled_from([0.5, 0.999999, 1.000001, 2.0, -1.0]), value=values)
def test_single_field_perturbation_never_lies(key, pick, how, factor, value):
    d = json.loads(json.dumps(_pool(key)))
    paths = list(_leaves(d))
    path = paths[pick % len(paths)]
    parent = d
    for p in path[:-1]:
        parent = parent[p]
    last = path[-1]
    if how == "scale" and type(parent[last]) in (int, float) and type(parent[last]) is not bool:
        parent[last] = parent[last] * factor
    elif how == "drop" and isinstance(parent, dict):
        del parent[last]
    else:
        parent[last] = value
    try:
        cert = Certificate.from_dict(d)
        cert.verify()
    except CertificateError:
        return                                  # refused: fine
    assert _truthful(d), (path, how)            # accepted: what it says is true
