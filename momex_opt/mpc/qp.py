"""The MPC quadratic program: formulated in CasADi once, handed to OSQP as sparse data.

Spec -> compile -> solve. :class:`QPSpec` (frozen) says what to optimize in scaled
units (:mod:`momex_opt.mpc.model`); :func:`compile_qp` writes the problem in CasADi
(decision variables, dynamics, constraints, cost) and extracts, once, the constant
sparse matrices of the QP and the affine maps from the parameter vector to its linear
cost term and its bounds:

    minimize    1/2 w' P w + (q0 + Mq p)' w
    subject to  l0 + Ml p  <=  C w  <=  u0 + Mu p

Decision vector ``w``: the states ``x_0..x_H`` (nx each), the inputs ``u_0..u_{H-1}``
(nu each), then, with ``cost="l1"``, the slacks ``s_k >= |u_k - u_ref,k|`` on the
thrust inputs, and with a deadband the slacks ``e_k >= 0`` of the soft position box.
Parameter vector ``p``: ``x0`` (nx), the state reference ``x_ref,0..H`` (nx (H+1)),
the input reference ``u_ref,0..H-1`` (nu H), the input bounds ``u_lo``, ``u_hi``
(nu each) and the radius of the thrust polygon (1); all scaled.

Constraint rows, in order: initial state (nx), dynamics (nx H), input box (nu H),
thrust polygon (``npoly`` directions per satellite and step, ``thrust_norm=
"euclidean"`` only), L1 slacks (2 per thrust input and step), deadband (2 per
position and step, and ``e >= 0``).
"""

from dataclasses import dataclass, field
import math

import casadi as ca
import numpy as np
import scipy.sparse

#: OSQP's infinity: a bound at or beyond it is no bound.
INF = 1e30
#: Sides of the polygon that approximates the Euclidean thrust bound from inside.
POLYGON_SIDES = 16


@dataclass(frozen=True, eq=False)
class QPSpec:
    """What the QP optimizes, in scaled units.

    Attributes
    ----------
    A, B : ndarray, shapes (nx, nx), (nx, nu)
        Scaled discrete model.
    horizon : int
    Q, R : ndarray, shapes (nx, nx), (nu, nu)
        Stage weights (Q PSD, R PD); with a deadband, Q is applied with the rows and
        columns of ``free_states`` removed.
    P : ndarray, shape (nx, nx) or None
        Terminal weight.
    thrust : ndarray of int
        Indices of the thrust inputs.
    nsats : int
    thrust_norm : {"axis", "euclidean"}
        ``"euclidean"``: the in-plane thrust (u_x, u_y) of each satellite in a regular
        ``POLYGON_SIDES``-gon inscribed in the circle of the bound radius.
    l1_weight : ndarray, shape (len(thrust),) or None
        Weights of ``|u - u_ref|`` on the thrust inputs (``cost="l1"``); the quadratic
        ``R`` is then applied times ``l1_regularization`` on those inputs.
    l1_regularization : float
    deadband : float or None
        Half-width of the soft position box, scaled.
    deadband_states : ndarray of int
        State indices of the boxed positions.
    free_states : ndarray of int
        States whose stage weight is dropped inside the deadband formulation.
    deadband_weight : float
        Exact-penalty weight on the box slacks (per scaled unit of violation).
    """

    A: np.ndarray
    B: np.ndarray
    horizon: int
    Q: np.ndarray
    R: np.ndarray
    P: object
    thrust: np.ndarray
    nsats: int
    thrust_norm: str = "axis"
    l1_weight: object = None
    l1_regularization: float = 1e-2
    deadband: object = None
    deadband_states: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    free_states: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    deadband_weight: float = 1.0

    @property
    def nx(self):
        return self.A.shape[0]

    @property
    def nu(self):
        return self.B.shape[1]


@dataclass(frozen=True, eq=False)
class CompiledQP:
    """Sparse data of the QP (see the module docstring); ``scipy.sparse`` CSC arrays.

    Attributes
    ----------
    P : csc_matrix, shape (nw, nw)
        Hessian (upper triangle for OSQP via :meth:`P_upper`).
    C : csc_matrix, shape (nc, nw)
    q0, l0, u0 : ndarray
    Mq, Ml, Mu : csc_matrix
        Affine maps of the parameter vector.
    nx, nu, horizon, np : int
    """

    P: object
    C: object
    q0: np.ndarray
    Mq: object
    l0: np.ndarray
    Ml: object
    u0: np.ndarray
    Mu: object
    nx: int
    nu: int
    horizon: int
    nparam: int
    build_time: float = 0.0

    @property
    def nw(self):
        return self.P.shape[0]

    def P_upper(self):
        return scipy.sparse.triu(self.P, format="csc")

    def x_slice(self, k):
        return slice(k * self.nx, (k + 1) * self.nx)

    def u_slice(self, k):
        off = (self.horizon + 1) * self.nx
        return slice(off + k * self.nu, off + (k + 1) * self.nu)

    def states(self, w):
        """States ``x_0..x_H`` from a solution, shape (H + 1, nx)."""
        return w[:(self.horizon + 1) * self.nx].reshape(self.horizon + 1, self.nx)

    def inputs(self, w):
        """Inputs ``u_0..u_{H-1}``, shape (H, nu)."""
        off = (self.horizon + 1) * self.nx
        return w[off:off + self.horizon * self.nu].reshape(self.horizon, self.nu)

    def q(self, p):
        return self.q0 + self.Mq @ p

    def bounds(self, p):
        return self.l0 + self.Ml @ p, self.u0 + self.Mu @ p


def parameter_layout(nx, nu, horizon):
    """Slices of the parameter vector: ``x0``, ``xref``, ``uref``, ``ulo``, ``uhi``, ``radius``."""
    sizes = [("x0", nx), ("xref", nx * (horizon + 1)), ("uref", nu * horizon), ("ulo", nu),
             ("uhi", nu), ("radius", 1)]
    out, off = {}, 0
    for name, size in sizes:
        out[name] = slice(off, off + size)
        off += size
    out["size"] = off
    return out


def _to_scipy(dm):
    """A CasADi DM (sparse) -> scipy CSC matrix."""
    sp = dm.sparsity()
    colind, row = sp.get_ccs()
    return scipy.sparse.csc_matrix((np.array(dm.nonzeros(), dtype=float), row, colind),
                                   shape=(dm.size1(), dm.size2()))


def _polygon(sides=POLYGON_SIDES):
    """Unit normals of the ``sides/2`` double-sided rows of the inscribed polygon, and the
    inner radius factor ``cos(pi/sides)`` (apothem of the polygon with vertices on the
    unit circle)."""
    ang = np.pi * np.arange(sides // 2) / (sides // 2)
    return np.stack([np.cos(ang), np.sin(ang)], axis=1), math.cos(math.pi / sides)


def formulate(spec):
    """Write the QP in CasADi.

    Returns
    -------
    w, p : casadi.SX
        Decision and parameter vectors.
    f : casadi.SX
        Objective.
    g, lbg, ubg : casadi.SX
        Constraint expressions and their bounds (affine in ``p``).
    """
    H, nx, nu = spec.horizon, spec.nx, spec.nu
    lay = parameter_layout(nx, nu, H)
    p = ca.SX.sym("p", lay["size"])
    X = ca.SX.sym("x", nx, H + 1)
    U = ca.SX.sym("u", nu, H)
    x0 = p[lay["x0"]]
    Xr = ca.reshape(p[lay["xref"]], nx, H + 1)
    Ur = ca.reshape(p[lay["uref"]], nu, H)
    ulo, uhi, radius = p[lay["ulo"]], p[lay["uhi"]], p[lay["radius"]]
    A, B = ca.DM(spec.A), ca.DM(spec.B)
    thr = [int(i) for i in spec.thrust]
    l1 = spec.l1_weight is not None
    db = spec.deadband is not None
    S = ca.SX.sym("s", len(thr), H) if l1 else ca.SX(0, H)
    pos = [int(i) for i in spec.deadband_states]
    E = ca.SX.sym("e", len(pos), H) if db else ca.SX(0, H)

    Qst = np.array(spec.Q, dtype=float)
    if db:
        Qst[spec.free_states, :] = 0.0
        Qst[:, spec.free_states] = 0.0
    Rw = np.array(spec.R, dtype=float)
    if l1:
        Rw[np.ix_(thr, thr)] *= spec.l1_regularization
    Qst, Rw = ca.DM(Qst), ca.DM(Rw)

    f = 0
    g, lbg, ubg = [X[:, 0]], [x0], [x0]
    for k in range(H):
        ex, eu = X[:, k] - Xr[:, k], U[:, k] - Ur[:, k]
        f += ca.bilin(Qst, ex, ex) + ca.bilin(Rw, eu, eu)
        g.append(X[:, k + 1] - ca.mtimes(A, X[:, k]) - ca.mtimes(B, U[:, k]))
        lbg.append(ca.SX.zeros(nx))
        ubg.append(ca.SX.zeros(nx))
    if spec.P is not None:
        ex = X[:, H] - Xr[:, H]
        f += ca.bilin(ca.DM(spec.P), ex, ex)
    for k in range(H):                                   # input box
        g.append(U[:, k])
        lbg.append(ulo)
        ubg.append(uhi)
    if spec.thrust_norm == "euclidean":                  # in-plane thrust polygon
        normals, apothem = _polygon()      # vertices on the circle: sides at apothem
        N = spec.nsats
        for k in range(H):
            for i in range(N):
                uxy = U[2 * i:2 * i + 2, k]
                for c in normals:
                    g.append(c[0] * uxy[0] + c[1] * uxy[1])
                    lbg.append(-apothem * radius)
                    ubg.append(apothem * radius)
    if l1:                                               # s >= |u - u_ref|
        w1 = ca.DM(np.asarray(spec.l1_weight, dtype=float))
        for k in range(H):
            eu = U[thr, k] - Ur[thr, k]
            f += ca.dot(w1, S[:, k])
            g += [eu - S[:, k], eu + S[:, k]]
            lbg += [-INF * ca.SX.ones(len(thr)), ca.SX.zeros(len(thr))]
            ubg += [ca.SX.zeros(len(thr)), INF * ca.SX.ones(len(thr))]
    if db:                                               # |pos - ref| <= deadband + e, e >= 0
        half = float(spec.deadband)
        for k in range(1, H + 1):
            ep = X[pos, k] - Xr[pos, k]
            e = E[:, k - 1]
            f += spec.deadband_weight * ca.sum1(e)
            g += [ep - e, ep + e, e]
            lbg += [-INF * ca.SX.ones(len(pos)), -half * ca.SX.ones(len(pos)),
                    ca.SX.zeros(len(pos))]
            ubg += [half * ca.SX.ones(len(pos)), INF * ca.SX.ones(len(pos)),
                    INF * ca.SX.ones(len(pos))]
    w = ca.vertcat(ca.vec(X), ca.vec(U), ca.vec(S), ca.vec(E))
    return w, p, f, ca.vertcat(*g), ca.vertcat(*lbg), ca.vertcat(*ubg)


def compile_qp(spec):
    """Formulate ``spec`` in CasADi and extract the QP's sparse data once.

    Returns
    -------
    CompiledQP
    """
    import time
    t0 = time.perf_counter()
    w, p, f, g, lbg, ubg = formulate(spec)
    Hf, grad = ca.hessian(f, w)
    Cg = ca.jacobian(g, w)
    zero_w = ca.DM.zeros(w.shape[0])
    # g = C w + g(0, p) (the L1 and deadband rows hold the references): its p-part
    # moves to the bounds, lbg - g(0, p) <= C w <= ubg - g(0, p)
    lo, hi = lbg - ca.substitute(g, w, zero_w), ubg - ca.substitute(g, w, zero_w)
    # every expression is at most quadratic in w and affine in p, so these are exact
    fun = ca.Function("qp_data", [w, p],
                      [Hf, ca.jacobian(grad, p), grad, Cg,
                       ca.jacobian(lo, p), lo, ca.jacobian(hi, p), hi])
    zero_p = ca.DM.zeros(p.shape[0])
    Hd, Mq, q0, Cd, Ml, l0, Mu, u0 = fun(zero_w, zero_p)
    return CompiledQP(P=_to_scipy(Hd), C=_to_scipy(Cd), q0=np.array(q0).ravel(),
                      Mq=_to_scipy(Mq), l0=np.array(l0).ravel(), Ml=_to_scipy(Ml),
                      u0=np.array(u0).ravel(), Mu=_to_scipy(Mu), nx=spec.nx, nu=spec.nu,
                      horizon=spec.horizon, nparam=p.shape[0],
                      build_time=time.perf_counter() - t0)
