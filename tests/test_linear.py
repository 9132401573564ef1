"""Linearized models (Sec. III): matrices of Eq. (21)/(24)/(29)/(34), python-control
StateSpace objects, ZOH discretization and the out-of-plane response of Eq. (23)."""

import control
import numpy as np
import pytest
import scipy.linalg

import momex_opt as mx
from momex_opt.exceptions import DimensionError, InputError



def _eq24_state_matrix(n, psi1, psi2, kp=0.0):
    """A = [[0, I], [-K, -C]] from the mass, Coriolis and stiffness matrices of Eq. (24),
    (29), typed from the paper (q = [x1, y1, x2, y2], M = I)."""
    C = np.array([[0, -2 * n, 0, 0], [2 * n, 0, 0, 0], [0, 0, 0, -2 * n], [0, 0, 2 * n, 0]])
    K = np.array([[-3 * n**2 - psi1 + kp, 0, psi1, 0],
                  [0, -psi1 + kp, 0, psi1],
                  [psi2, 0, -3 * n**2 - psi2 + kp, 0],
                  [0, psi2, 0, -psi2 + kp]])
    return np.block([[np.zeros((4, 4)), np.eye(4)], [-K, -C]])


def test_eq24_eq29_matrices(paper_pair):
    # Eq. (24) open loop and Eq. (29) with kp: psi_i = alpha/(m_i d) (Eq. 25).
    eq = paper_pair
    n = eq.n
    d = 110.0                                   # z1 - z2 of Eq. (45)
    psi1, psi2 = eq.alpha[0] / (1000.0 * d), eq.alpha[0] / (100.0 * d)
    # Eq. (25)-(26): psi1 = z1 n^2/d, psi2 = -z2 n^2/d, psi1 + psi2 = n^2
    assert psi1 == pytest.approx(10.0 * n**2 / d, rel=1e-13)
    assert psi1 + psi2 == pytest.approx(n**2, rel=1e-13)
    scale = n**2                                 # size of the stiffness entries
    for kp in (0.0, 4.01 * n**2):
        A, B = mx.inplane_matrices(eq, kp=kp)
        np.testing.assert_allclose(A, _eq24_state_matrix(n, psi1, psi2, kp), rtol=0,
                                   atol=1e-13 * scale)
        np.testing.assert_array_equal(B, np.vstack([np.zeros((4, 4)), np.eye(4)]))


def test_eq34_matrix_three_unequal(leo):
    # Eq. (34) for three unequal masses / spacings: the x and y rows of satellite 2 are
    # alpha12/(m2 d1) (dq2 - dq1) + alpha23/(m2 d2)(dq2 - dq3) - Kp dq2 (+3n^2 dx2, Coriolis).
    m = np.array([300.0, 80.0, 150.0])
    dz = np.array([4.0, 9.0])
    eq = mx.chain_equilibrium(m, dz, leo)
    n, kp, kd = leo.n, 7.0 * leo.n**2, 0.3 * leo.n
    a12, a23 = eq.alpha
    G_ref = np.array([[a12 / (m[0] * dz[0]), -a12 / (m[0] * dz[0]), 0],
                      [-a12 / (m[1] * dz[0]), a12 / (m[1] * dz[0]) + a23 / (m[1] * dz[1]),
                       -a23 / (m[1] * dz[1])],
                      [0, -a23 / (m[2] * dz[1]), a23 / (m[2] * dz[1])]])
    np.testing.assert_allclose(mx.coupling_matrix(eq), G_ref, rtol=1e-13, atol=0)
    np.testing.assert_allclose(mx.coupling_matrix(eq, sparse=True).toarray(), G_ref, rtol=1e-13)
    A, _ = mx.inplane_matrices(eq, kp=kp, kd=kd)
    # Rows of satellite index 1 (x: state 2, y: state 3) of the acceleration block
    ax, ay = A[6 + 2], A[6 + 3]
    exp_x = np.zeros(12)
    exp_x[[0, 2, 4]] = G_ref[1] * [1, 1, 1]
    exp_x[2] += 3 * n**2 - kp
    exp_x[6 + 3] = 2 * n                  # +2n dy2'
    exp_x[6 + 2] = -kd
    exp_y = np.zeros(12)
    exp_y[[1, 3, 5]] = G_ref[1]
    exp_y[3] -= kp
    exp_y[6 + 2] = -2 * n                 # -2n dx2'
    exp_y[6 + 3] = -kd
    np.testing.assert_allclose(ax, exp_x, rtol=0, atol=1e-13 * np.abs(G_ref).max())
    np.testing.assert_allclose(ay, exp_y, rtol=0, atol=1e-13 * np.abs(G_ref).max())


def test_coupling_eigenvalues_and_tilt_mode(leo):
    # G = M^-1 L is similar to a symmetric PSD matrix: real eigenvalues >= 0, one 0 per
    # chain (translation), and G z* = n^2 z* (z rows of Eq. 3). Reference: numpy's
    # general (nonsymmetric) eigensolver on the dense G.
    eq = mx.chain_equilibrium([40.0, 3.0, 900.0, 12.0, 60.0], [2.0, 0.5, 7.0, 1.0], leo)
    G = mx.coupling_matrix(eq)
    ref = np.sort(np.linalg.eigvals(G).real)
    lam = mx.coupling_eigenvalues(eq)
    scale = np.abs(ref).max()
    np.testing.assert_allclose(lam, ref, rtol=0, atol=1e-12 * scale)
    assert mx.coupling_eigenvalues(eq, select="max") == pytest.approx(ref[-1], rel=1e-12)
    np.testing.assert_allclose(G @ eq.positions[:, 2], leo.n**2 * eq.positions[:, 2],
                               rtol=0, atol=1e-12 * scale * np.abs(eq.positions[:, 2]).max())
    assert abs(lam[0]) < 1e-12 * scale


def test_inplane_statespace(five_craft):
    N = 5
    sys = mx.inplane_model(five_craft, kp=13.5 * five_craft.n**2, kd=0.1 * five_craft.n)
    assert isinstance(sys, control.StateSpace)
    assert (sys.nstates, sys.ninputs, sys.noutputs) == (4 * N, 2 * N, 4 * N)
    assert control.isctime(sys, strict=True)
    assert sys.state_labels == ([f"d{a}{i}" for i in range(N) for a in "xy"]
                                + [f"v{a}{i}" for i in range(N) for a in "xy"])
    assert sys.input_labels == [f"u{a}{i}" for i in range(N) for a in "xy"]
    assert sys.output_labels == sys.state_labels
    np.testing.assert_array_equal(sys.C, np.eye(4 * N))
    np.testing.assert_array_equal(sys.D, np.zeros((4 * N, 2 * N)))
    A, B = mx.inplane_matrices(five_craft, kp=13.5 * five_craft.n**2, kd=0.1 * five_craft.n)
    np.testing.assert_array_equal(sys.A, A)
    np.testing.assert_array_equal(sys.B, B)
    # Independent reference, Eq. (34) written out satellite by satellite. Five 1000 kg
    # craft at z = 20, 10, 0, -10, -20 m (Eq. 47), d = 10 m: Eq. (18) alpha_k =
    # n^2 sum_{j<=k} m_j z_j = (2, 3, 3, 2) 1e4 n^2 N, so psi_k = alpha_k / (m d) =
    # (2, 3, 3, 2) n^2 and G (row i: sum of adjacent psi on the diagonal, -psi off it).
    n = five_craft.n
    kp, kd = 13.5 * n**2, 0.1 * n
    np.testing.assert_allclose(five_craft.alpha, np.array([2, 3, 3, 2]) * 1e4 * n**2, rtol=1e-12)
    G = n**2 * np.array([[2, -2, 0, 0, 0], [-2, 5, -3, 0, 0], [0, -3, 6, -3, 0],
                         [0, 0, -3, 5, -2], [0, 0, 0, -2, 2]], dtype=float)
    ref = np.zeros((4 * N, 4 * N))
    for i in range(N):
        x, y, vx, vy = 2 * i, 2 * i + 1, 2 * N + 2 * i, 2 * N + 2 * i + 1
        ref[x, vx] = ref[y, vy] = 1.0                          # q' = v
        for j in range(N):                                     # exchange-force coupling
            ref[vx, 2 * j] += G[i, j]
            ref[vy, 2 * j + 1] += G[i, j]
        ref[vx, x] += 3 * n**2 - kp                            # tidal term, PD law Eq. (28)
        ref[vy, y] += -kp
        ref[vx, vx], ref[vy, vy] = -kd, -kd
        ref[vx, vy], ref[vy, vx] = 2 * n, -2 * n                # Coriolis, Eq. (1)
    np.testing.assert_allclose(sys.A, ref, rtol=0, atol=1e-12 * n**2)
    B_ref = np.zeros((4 * N, 2 * N))
    B_ref[2 * N:, :] = np.eye(2 * N)                           # u_i: acceleration on (x_i, y_i)
    np.testing.assert_array_equal(sys.B, B_ref)


def test_outofplane_statespace(leo):
    eq = mx.chain_equilibrium([10.0, 20.0, 30.0], [1.0, 2.0], leo)
    sys = mx.outofplane_model(eq)
    assert isinstance(sys, control.StateSpace)
    assert (sys.nstates, sys.ninputs, sys.noutputs) == (6, 3 + 2, 6)
    assert sys.state_labels == ["dz0", "dz1", "dz2", "vz0", "vz1", "vz2"]
    assert sys.input_labels == ["uz0", "uz1", "uz2", "dalpha0", "dalpha1"]


def test_outofplane_poles_eq23(paper_pair, five_craft):
    # Eq. (21)-(23), (33): decoupled harmonic oscillators dz'' + n^2 dz = 0, poles +-i n.
    # Both numpy and python-control's poles(); for a diagonalizable matrix with
    # entries O(1) in units of n the eigenvalue error is O(eps).
    for eq in (paper_pair, five_craft):
        sys = mx.outofplane_model(eq)
        for p in (np.linalg.eigvals(sys.A), sys.poles()):
            p = np.asarray(p) / eq.n
            np.testing.assert_allclose(p.real, 0.0, atol=1e-12)
            np.testing.assert_allclose(np.abs(p.imag), 1.0, rtol=1e-12)
            assert (p.imag > 0).sum() == eq.nsats


def test_eq23_initial_response(paper_pair):
    # Eq. (23): dz_i(t) = dz_i(0) cos nt + dz_i'(0)/n sin nt, with the Eq. (46)
    # initial perturbation dz1(0) = 0.01 m and an assumed rate on satellite 2.
    eq = paper_pair
    n = eq.n
    sys = mx.outofplane_model(eq)
    x0 = np.array([0.01, 0.0, 0.0, 2e-5])
    T = np.linspace(0.0, 3 * 2 * np.pi / n, 601)
    resp = control.initial_response(sys, T, x0)
    z_ref = np.vstack([x0[0] * np.cos(n * T) + x0[2] / n * np.sin(n * T),
                       x0[1] * np.cos(n * T) + x0[3] / n * np.sin(n * T)])
    # python-control propagates with the exact matrix exponential per step; 600 steps
    # accumulate ~1e-13 relative error, so rtol-equivalent atol 1e-10 * amplitude.
    amp = np.abs(z_ref).max()
    np.testing.assert_allclose(resp.outputs[:2], z_ref, rtol=0, atol=1e-10 * amp)


def test_outofplane_alpha_step_forced_response(paper_pair):
    # A step d alpha on the link pushes 1 up and 2 down: dz_i'' + n^2 dz_i = +-d alpha/m_i,
    # solution (d alpha/(m_i n^2)) (1 - cos nt) with signs +, - (closed form).
    eq = paper_pair
    n = eq.n
    sys = mx.outofplane_model(eq)
    T = np.linspace(0.0, 2 * 2 * np.pi / n, 401)
    U = np.zeros((3, T.size))
    U[2] = 1e-4                                    # d alpha = 0.1 mN
    resp = control.forced_response(sys, T, U)
    ref = 1e-4 / (np.array([[1000.0], [-100.0]]) * n**2) * (1 - np.cos(n * T))
    np.testing.assert_allclose(resp.outputs[:2], ref, rtol=0, atol=1e-10 * np.abs(ref).max())


@pytest.mark.parametrize("dt", [1.0, 60.0, 600.0])
def test_discretize_zoh_matches_expm(paper_pair, dt):
    # ZOH: [[Ad, Bd], [0, I]] = expm([[A, B], [0, 0]] dt) (Van Loan's block exponential).
    n = paper_pair.n
    sys = mx.inplane_model(paper_pair, kp=5 * n**2, kd=0.5 * n)
    dsys = mx.discretize(sys, dt)
    assert isinstance(dsys, control.StateSpace) and dsys.dt == dt
    ns, ni = sys.nstates, sys.ninputs
    M = np.zeros((ns + ni, ns + ni))
    M[:ns, :ns], M[:ns, ns:] = sys.A, sys.B
    E = scipy.linalg.expm(M * dt)
    # Both are scaling-and-squaring Pade exponentials of the same matrix: agreement to
    # ~1e-13 of the entries' size.
    np.testing.assert_allclose(dsys.A, E[:ns, :ns], rtol=0, atol=1e-12)
    np.testing.assert_allclose(dsys.B, E[:ns, ns:], rtol=0, atol=1e-12 * max(dt, 1.0) ** 2)
    np.testing.assert_array_equal(dsys.C, sys.C)
    # Ad = expm(A dt) also from the eigen-decomposition (second method; A is
    # diagonalizable for this kd > 0 case).
    w, V = np.linalg.eig(sys.A)
    Ad = (V @ np.diag(np.exp(w * dt)) @ np.linalg.inv(V)).real
    np.testing.assert_allclose(dsys.A, Ad, rtol=0, atol=1e-9)


def test_discretize_bad_input(paper_pair):
    sys = mx.inplane_model(paper_pair)
    with pytest.raises(InputError, match=r"dt = -1\.0: must be > 0") as err:
        mx.discretize(sys, -1.0)
    assert err.value.field == "dt"
    with pytest.raises(InputError, match=r"sys is a StateSpace with dt = 1\.0: must be a continuous-time control\.StateSpace"):
        mx.discretize(mx.discretize(sys, 1.0), 1.0)


def test_relative_along_track_projector(paper_pair):
    # Variant after Eq. (28): y feedback acts on dy_i - ybar, ybar = (m1 dy1 + m2 dy2)/(m1 + m2);
    # so a common along-track shift gets no restoring force and kp does not touch y rows
    # along the centroid direction.
    eq = paper_pair
    n, kp = eq.n, 2 * eq.n**2
    A, _ = mx.inplane_matrices(eq, kp=kp, along_track="relative")
    A0, _ = mx.inplane_matrices(eq, kp=0.0)
    m = np.array([1000.0, 100.0])
    P = np.eye(2) - np.outer(np.ones(2), m / m.sum())
    Ky = A[4:, :4][1::2, 1::2] - A0[4:, :4][1::2, 1::2]
    np.testing.assert_allclose(Ky, -kp * P, rtol=1e-13, atol=1e-13 * kp)
    shift = np.zeros(8)
    shift[[1, 3]] = 1.0                          # dy1 = dy2 = 1 m
    np.testing.assert_allclose((A - A0) @ shift, 0.0, atol=1e-13 * kp)


def test_gain_shapes(paper_pair, five_craft):
    n = paper_pair.n
    with pytest.raises(DimensionError,
                       match=r"kp has shape \(3,\): expected a scalar or shape \(2,\)") as err:
        mx.inplane_matrices(paper_pair, kp=[n**2] * 3)
    assert err.value.field == "kp"
    with pytest.raises(DimensionError, match=r"kd has shape \(2, 2\): expected a scalar or shape \(5,\)"):
        mx.inplane_model(five_craft, kp=1e-5, kd=np.ones((2, 2)))
    with pytest.raises(DimensionError, match=r"kp has shape \(1,\): expected a scalar or shape \(2,\)"):
        mx.outofplane_matrices(paper_pair, kp=[1e-6])
    with pytest.raises(InputError, match=r"kp\[1\] = nan: must be finite"):
        mx.inplane_matrices(paper_pair, kp=[1e-6, np.nan])
    with pytest.raises(InputError, match=r"along_track = 'sideways'"):
        mx.inplane_matrices(paper_pair, along_track="sideways")
    with pytest.raises(InputError, match=r"equilibrium = .*must be an Equilibrium"):
        mx.inplane_model("not an equilibrium")


def test_per_satellite_gains(paper_pair):
    # kp_i, kd_i per satellite: Eq. (29) with Kp replaced by Kp_i on satellite i's x and
    # y rows, plus the rate term kd_i on the Coriolis matrix's diagonal.
    eq = paper_pair
    n = eq.n
    kp = np.array([4.5, 6.0]) * n**2
    kd = np.array([0.2, 0.7]) * n
    A, _ = mx.inplane_matrices(eq, kp=kp, kd=kd)
    psi1, psi2 = eq.alpha[0] / (1000.0 * 110.0), eq.alpha[0] / (100.0 * 110.0)
    ref = _eq24_state_matrix(n, psi1, psi2)
    ref[4:, :4] -= np.diag(np.repeat(kp, 2))
    ref[4:, 4:] -= np.diag(np.repeat(kd, 2))
    np.testing.assert_allclose(A, ref, rtol=0, atol=1e-13 * n**2)


def test_coupling_eigenvalues_select_validated(leo):
    # Bad input raises for every formation size (a single satellite included).
    for eq in (mx.chain_equilibrium([5.0], [], leo), mx.chain_equilibrium([1.0] * 3, [1, 1], leo)):
        with pytest.raises(InputError, match=r"select = 'top': must be 'all' or 'max'") as err:
            mx.coupling_eigenvalues(eq, select="top")
        assert err.value.field == "select"


# ------------------------------------- gaps found by mutation testing (issue 13)
def test_models_pass_their_arguments_and_names(paper_pair):
    eq = paper_pair
    n = eq.n
    kp, kd = 4.5 * n**2, 0.2 * n
    rel = mx.inplane_model(eq, kp, kd, along_track="relative")
    ab = mx.inplane_model(eq, kp, kd)
    # the relative law reaches the model: the y rows differ from the absolute law's
    np.testing.assert_array_equal(rel.A, mx.inplane_matrices(eq, kp, kd, "relative")[0])
    assert np.abs(rel.A - ab.A).max() > 0.1 * kp
    assert rel.name == ab.name == "inplane"
    out = mx.outofplane_model(eq, kp=2 * n**2, kd=0.3 * n)
    assert out.name == "outofplane"
    assert out.output_labels == out.state_labels == ["dz0", "dz1", "vz0", "vz1"]
    # Eq. (21) with thruster PD on z: dz'' = -(n^2 + kp) dz - kd dz', typed per satellite
    A_ref = np.zeros((4, 4))
    A_ref[0, 2] = A_ref[1, 3] = 1.0
    A_ref[2, 0] = A_ref[3, 1] = -(n**2 + 2 * n**2)
    A_ref[2, 2] = A_ref[3, 3] = -0.3 * n
    np.testing.assert_allclose(out.A, A_ref, rtol=1e-15, atol=0)
    np.testing.assert_allclose(mx.outofplane_matrices(eq, 2 * n**2, 0.3 * n)[0], A_ref,
                               rtol=1e-15, atol=0)
    # kp alone and kd alone go where they belong
    np.testing.assert_allclose(mx.outofplane_model(eq, kp=2 * n**2).A[2:, :2],
                               -3 * n**2 * np.eye(2), rtol=1e-15)
    np.testing.assert_allclose(mx.outofplane_model(eq, kd=0.3 * n).A[2:, 2:],
                               -0.3 * n * np.eye(2), rtol=1e-15)
    with pytest.raises(DimensionError, match=r"^kd ") as err:
        mx.outofplane_matrices(eq, kd=[1.0, 2.0, 3.0])
    assert err.value.field == "kd"


def test_coupling_eigenvalues_of_one_satellite_is_a_float(leo):
    one = mx.chain_equilibrium([10.0], [], leo)
    top = mx.coupling_eigenvalues(one, select="max")
    assert type(top) is float and top == 0.0
    np.testing.assert_array_equal(mx.coupling_eigenvalues(one), [0.0])


def test_zero_force_link_is_not_a_coupling(leo):
    # three free flyers on the along-track axis (no force needed, Eq. 11-12) and a link
    # between the outer two that carries alpha = 0: it couples nothing (G = 0)
    eq = mx.solve_equilibrium([1.0, 2.0, 3.0], [[0, 0, 0], [0, -10.0, 0], [0, 10.0, 0]],
                              [[0, 2]], leo)
    assert eq.alpha.tolist() == [0.0]
    np.testing.assert_array_equal(mx.coupling_eigenvalues(eq), [0.0, 0.0, 0.0])
    assert mx.critical_gain(eq) == pytest.approx(3 * leo.n**2, rel=1e-15)


def test_discretize_refusals_name_sys_and_the_rate(paper_pair):
    import warnings
    sys = mx.inplane_model(paper_pair)
    n = paper_pair.n
    unspecified = control.ss(sys.A, sys.B, sys.C, sys.D, dt=None)   # no time base
    discrete = control.ss(sys.A, sys.B, sys.C, sys.D, dt=0.5)
    for bad, msg in ((unspecified, r"^sys is a StateSpace with dt = None: must be a "
                                   r"continuous-time control\.StateSpace$"),
                     (discrete, r"^sys is a StateSpace with dt = 0\.5: must be"),
                     (np.eye(2), r"^sys is a ndarray: must be a continuous-time")):
        with pytest.raises(InputError, match=msg) as err:
            mx.discretize(bad, 1.0)
        assert err.value.field == "sys"
    # overflow: refused with the growth rate of Eq. (27), 1.12 n, and no floating-point
    # warnings on the way (the overflow is expected and handled)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(InputError, match=r"overflows \(largest growth rate ([0-9.e-]+) 1/s") as err:
            mx.discretize(sys, 1e12)
    import re
    rate = float(re.search(r"growth rate ([0-9.e-]+) 1/s", str(err.value)).group(1))
    assert rate == pytest.approx(1.1180 * n, rel=2e-3)       # printed to 3 digits


def test_refusing_a_non_equilibrium_names_the_field():
    from momex_opt.linear import coupling_tridiagonal, link_stiffness
    for f in (mx.coupling_matrix, coupling_tridiagonal, mx.coupling_eigenvalues,
              mx.inplane_matrices, mx.outofplane_matrices, link_stiffness):
        with pytest.raises(InputError, match=r"^equilibrium = 3: must be an Equilibrium \(see ") as err:
            f(3)
        assert err.value.field == "equilibrium"


@pytest.mark.parametrize("z, links, alpha_n2", [
    ([1.5, -1.0, -2.0], [[0, 1], [0, 2]], [1.0, 2.0]),    # V: two links hang from 0
    ([2.0, 1.0, -3.0], [[0, 2], [1, 2]], [2.0, 1.0]),     # inverted V: 0 and 1 pull on 2
])
def test_tridiagonal_form_refuses_branching_links(leo, z, links, alpha_n2):
    # Balanced (Eq. 3: alpha = m n^2 |z| on each hanging satellite, unit masses except a
    # heavier top in the V) but not a chain: the tridiagonal form does not exist.
    from momex_opt.linear import coupling_tridiagonal
    m = [2.0, 1.0, 1.0] if links == [[0, 1], [0, 2]] else [1.0, 1.0, 1.0]
    eq = mx.Equilibrium(masses=np.array(m), positions=np.array([[0, 0, v] for v in z]),
                        links=np.array(links), alpha=np.array(alpha_n2) * leo.n**2, orbit=leo)
    with pytest.raises(InputError, match=r"^links: the force-carrying links do not form chains; "
                                         r"use coupling_matrix for a general graph$") as err:
        coupling_tridiagonal(eq)
    assert err.value.field == "links"


def test_tridiagonal_form_is_the_symmetrized_coupling(leo):
    # S = M^1/2 G M^-1/2 (symmetric, similar to G): diagonal and off-diagonal, with the
    # sign of -W (negative off-diagonals), from the dense G of test_eq34 / numpy
    from momex_opt.linear import coupling_tridiagonal
    eq = mx.chain_equilibrium([300.0, 80.0, 150.0, 40.0], [4.0, 9.0, 2.0], leo)
    order, d, e = coupling_tridiagonal(eq)
    np.testing.assert_array_equal(order, [0, 1, 2, 3])
    sq = np.sqrt(eq.masses)
    S = sq[:, None] * mx.coupling_matrix(eq) / sq[None, :]
    scale = np.abs(S).max()
    np.testing.assert_allclose(d, np.diag(S), rtol=0, atol=1e-14 * scale)
    np.testing.assert_allclose(e, np.diag(S, 1), rtol=0, atol=1e-14 * scale)
    assert (e < 0).all()
    one = mx.chain_equilibrium([10.0], [], leo)
    order, d, e = coupling_tridiagonal(one)
    assert order.tolist() == [0] and d.tolist() == [0.0] and e.shape == (0,)
