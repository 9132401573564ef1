"""Issue 8, "accepted although the stability claim is false": one forged file per class.

Each forgery is built from a genuine certificate (or from a certificate that is genuine
for a *different* model than the one the file names) and verified VALID on the code
before this change (main at c625d08; see the commit message for the run); here each
is refused with a message naming the field and the rule. Where the claim is about a
formation, the reference that it is false is the dense eigenvalues of the closed loop
rebuilt from the formation the file names.
"""

import json

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.certify import Certificate, CertificateError, certify, verify_file
from momex_opt.certify.api import _problem
from momex_opt.certify.certificate import model_hash
from momex_opt.certify.modal import lyapunov_blocks
from momex_opt.certify.models import (closed_loop_blocks, modal_description, pd_block_gain,
                                      symmetric_coupling)
from momex_opt.certify.scaling import Scaling
from momex_opt.formation import combine_equilibria

ORBIT = mx.Orbit(radius=6800e3)


def _rehash(d):
    d["model_hash"] = model_hash(d["models"] if d["form"] == "dense" else None,
                                 d["modal"] if d["form"] == "modal" else None, d["problem"])
    return d


def _five():
    return mx.chain_equilibrium([1000.0] * 5, [10.0] * 4, ORBIT)


def _unequal():
    # same gains as on _five(): unstable (dense eigenvalues, asserted where used)
    return mx.chain_equilibrium([100.0, 5000, 100, 5000, 100], [10.0] * 4, ORBIT)


def _abscissa(eq, kp, kd):
    """Dense reference: max Re eig of the formation's closed loop, 1/s."""
    return float(np.linalg.eigvals(mx.inplane_matrices(eq, kp, kd)[0]).real.max())


def _genuine(method, kd_n=2.0, factor=1.5):
    eq = _five()
    kp = factor * mx.critical_gain(eq)
    return eq, kp, certify(eq, kp, kd_n * eq.n, method=method).to_dict()


def _modal_for(eq, kp, kd, stiffness):
    """A modal certificate that is genuine for eq's masses and links with ``stiffness``."""
    n = eq.n
    md = modal_description(eq)
    md["stiffness"] = list(map(float, stiffness))
    lam = np.linalg.eigvalsh(symmetric_coupling(md["masses"], md["links"], md["stiffness"])
                             / n**2)
    K1 = pd_block_gain(kp, kd)
    Ak, _ = closed_loop_blocks(K1, n, lam)
    alpha = float(np.linalg.eigvals(Ak).real.max())
    assert alpha < 0                      # the stored model is stable ...
    s = 0.5 * -alpha
    N = eq.nsats
    c = Certificate(kind="exponential", form="modal", decay_rate=s * n,
                    P=lyapunov_blocks(Ak, s), K=K1, modal=md, scaling={"t0": 1.0 / n},
                    gains={"type": "pd", "kp": [kp] * N, "kd": [kd] * N,
                           "along_track": "absolute"},
                    problem=_problem(eq), spectral_abscissa=alpha * n)
    return _rehash(c.to_dict())


# ------------------------------------------------------------------ the forgeries
def forge_vertices_empty():
    """1: problem {"vertices": []} on a model whose coupling is scaled by 0.9."""
    eq = _five()
    kp, kd = 0.95 * mx.critical_gain(eq), eq.n
    assert _abscissa(eq, kp, kd) > 0      # ... the formation is not
    d = _modal_for(eq, kp, kd, 0.9 * np.asarray(modal_description(eq)["stiffness"]))
    d["problem"] = {"vertices": []}
    return _rehash(d), r"problem.vertices = \[\]: must be a non-empty list"


def forge_vertices_null():
    """1: problem {"vertices": null}, same model."""
    d, _ = forge_vertices_empty()
    d["problem"] = {"vertices": None}
    return _rehash(d), r"problem.vertices = None: must be a non-empty list"


def forge_formation_beside_vertices():
    """2: an unstable formation at the top level of problem beside a checked vertex list."""
    eq, kp, d = _genuine("lmi")
    assert _abscissa(_unequal(), kp, 2 * eq.n) > 0
    d["problem"] = {**_problem(_unequal()), "vertices": [d["problem"]]}
    return _rehash(d), r"problem: unknown keys \[.*'masses_kg'.*\]"


def forge_renamed_key():
    """3: masses_kg renamed to masses: the formation check was skipped."""
    eq, kp, d = _genuine("modal")
    assert _abscissa(_unequal(), kp, 2 * eq.n) > 0
    q = _problem(_unequal())
    q["masses"] = q.pop("masses_kg")
    d["problem"] = q
    return _rehash(d), r"problem: missing keys \['masses_kg'\]; unknown keys \['masses'\]"


def forge_absolute_model_tolerance():
    """4: far orbit, kp = kd = 0: the stiffness block replaced by -c I within 1e-12 max|A|."""
    orbit = mx.Orbit(radius=1.5e9)
    eq = mx.chain_equilibrium([1000.0] * 3, [10.0] * 2, orbit)
    n, N = eq.n, 3
    A, B = mx.inplane_matrices(eq, 0.0, 0.0)
    assert np.linalg.eigvals(A).real.max() > 0.1 * n          # truly unstable
    c = 1e-13
    Af = A.copy()
    Af[2 * N:, :2 * N] = -c * np.eye(2 * N)                   # x'' = -c x + Coriolis
    assert np.abs(Af - A).max() <= 1e-12 * np.abs(A).max()    # inside the old tolerance
    P = np.diag(np.r_[np.full(2 * N, c), np.ones(2 * N)])     # energy: V' = 0 exactly
    sc = Scaling.for_equilibrium(eq)
    cert = Certificate(kind="lyapunov", form="dense", decay_rate=0.0, P=P,
                       K=np.zeros((2 * N, 4 * N)), models=[{"A": Af, "B": B}],
                       scaling=sc.to_dict(), problem=_problem(eq))
    return _rehash(cert.to_dict()), (r"vertex 0: the stored A is not the in-plane model of "
                                     r"the stored formation .*relative difference <= 1e-12")


def forge_modal_stiffness_relative_to_largest():
    """5: a light chain beside two very heavy bodies, its stiffness halved."""
    heavy = mx.chain_equilibrium([1e14, 1e14], [10.0], ORBIT)
    light = mx.chain_equilibrium([1.0, 1.0, 1.0], [10.0, 10.0], ORBIT, y=100.0)
    eq = combine_equilibria([heavy, light])
    kp, kd = 0.8 * mx.critical_gain(eq), eq.n
    assert _abscissa(eq, kp, kd) > 0
    w = np.asarray(modal_description(eq)["stiffness"])
    w[1:] *= 0.5                                             # the light chain's links
    return _modal_for(eq, kp, kd, w), r"the modal data .* are not those of the stored formation"


def forge_relative_dense_no_chains():
    """6: along_track 'relative' with chains [] (identity projector), exponential."""
    eq, _, d = _genuine("lmi")
    d["gains"].update(along_track="relative", chains=[], masses=eq.masses.tolist())
    return d, r"gains.along_track = 'relative' has an exact zero eigenvalue"


def forge_relative_modal():
    """6: along_track 'relative' on a modal certificate (ignored before)."""
    _, _, d = _genuine("modal")
    d["gains"]["along_track"] = "relative"
    return d, r"gains.along_track = 'relative': modal certificates are for the absolute law"


def forge_relative_lyapunov_wrong_chains():
    """6: a Lyapunov dense certificate for the relative law on chains that are not the
    formation's (chains [] makes the projector the identity)."""
    eq = _five()
    d = certify(eq, 1.5 * mx.critical_gain(eq), 0.0, method="lmi").to_dict()
    d["gains"].update(along_track="relative", chains=[], masses=eq.masses.tolist())
    return d, r"gains.chains = \[\]: must be the formation's chains \[\[0, 1, 2, 3, 4\]\]"


def forge_gain_type_upper_case():
    """7: gains.type 'PD' and a kp that is not the K's."""
    _, _, d = _genuine("modal")
    d["gains"].update(type="PD", kp=[0.5 * v for v in d["gains"]["kp"]])
    return d, r"gains.type = 'PD': must be one of \('pd', 'matrix'\)"


def forge_gain_type_matrix_with_pd_values():
    """7: gains.type 'matrix' carrying kp, kd that are not the K's."""
    _, _, d = _genuine("lmi")
    d["gains"].update(type="matrix", kp=[0.5 * v for v in d["gains"]["kp"]])
    return d, r"gains: unknown keys \['along_track', 'kd', 'kp'\]"


def forge_modal_kp_wrong_length():
    """7: a modal kp list of 3 values for 5 satellites."""
    _, _, d = _genuine("modal")
    d["gains"]["kp"] = d["gains"]["kp"][:3]
    d["gains"]["kd"] = d["gains"]["kd"][:3]
    return d, r"gains.kp has 3 values: one per satellite \(5\)"


def forge_duplicate_key():
    """8: decay_rate twice: Python keeps the last (genuine), other readers the first."""
    _, _, d = _genuine("modal")
    text = json.dumps(d)
    rate = f'"decay_rate": {json.dumps(d["decay_rate"])}'
    assert text.count(rate) == 1
    return text.replace(rate, f'"decay_rate": {100 * d["decay_rate"]!r}, {rate}'), \
        r"duplicate key 'decay_rate'"


def forge_rate_as_string():
    """9: decay_rate "1e-0_5": 1e-5 in Python, 1 elsewhere."""
    _, _, d = _genuine("modal")
    assert float("1e-0_5") == 1e-5 < d["decay_rate"]
    d["decay_rate"] = "1e-0_5"
    return d, r"decay_rate = '1e-0_5': must be a JSON number"


def forge_P_entry_as_string():
    """9: one entry of P as a string."""
    _, _, d = _genuine("modal")
    d["P"][0][0][0] = repr(d["P"][0][0][0])
    return d, r"P: must be a rectangular 3-dimensional list of JSON numbers"


def forge_growth_uncapped():
    """10: a 'lyapunov' certificate for a model with eigenvalue +1e-3 1/s (tolerance
    relative to ||A|| ||P||, nothing capped the growth)."""
    A = np.diag([1e-3, -1.0])
    cert = Certificate(kind="lyapunov", form="dense", decay_rate=0.0, P=np.diag([1.0, 1e5]),
                       K=np.zeros((1, 2)), models=[{"A": A, "B": np.zeros((2, 1))}],
                       scaling={"t0": 1.0, "d": [1.0, 1.0]})
    return _rehash(cert.to_dict()), (r"Lyapunov certificate, but the closed loop has an "
                                     r"eigenvalue with real part 0.001 1/s")


FORGERIES = {f.__name__[len("forge_"):]: f for f in (
    forge_vertices_empty, forge_vertices_null, forge_formation_beside_vertices,
    forge_renamed_key, forge_absolute_model_tolerance,
    forge_modal_stiffness_relative_to_largest, forge_relative_dense_no_chains,
    forge_relative_modal, forge_relative_lyapunov_wrong_chains, forge_gain_type_upper_case,
    forge_gain_type_matrix_with_pd_values, forge_modal_kp_wrong_length, forge_duplicate_key,
    forge_rate_as_string, forge_P_entry_as_string, forge_growth_uncapped)}


def write_forgery(name, path):
    """Write forgery ``name`` to ``path``; return the message pattern it must be refused with."""
    data, match = FORGERIES[name]()
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return match


@pytest.mark.parametrize("name", sorted(FORGERIES))
def test_forgery_is_refused(name, tmp_path):
    f = tmp_path / f"{name}.json"
    match = write_forgery(name, f)
    with pytest.raises(CertificateError, match=match):
        verify_file(f)


def test_far_orbit_formation_certifies_genuinely():
    # the far-orbit formation of forgery 4 is certifiable under real gains: the refusal
    # there is the stored model, not the orbit
    eq = mx.chain_equilibrium([1000.0] * 3, [10.0] * 2, mx.Orbit(radius=1.5e9))
    cert = certify(eq, 1.5 * mx.critical_gain(eq), eq.n, method="lmi")
    assert cert.verify()
    assert cert.spectral_abscissa == pytest.approx(
        _abscissa(eq, 1.5 * mx.critical_gain(eq), eq.n), rel=1e-6)
