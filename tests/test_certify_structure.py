"""Structure of momex_opt.certify: imports flow one way; analysis backends by name."""

import ast
from pathlib import Path

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.certify import lmi
from momex_opt.certify.api import _problem
from momex_opt.certify.models import pd_gain_matrix
from momex_opt.certify.scaling import Scaling

PKG = Path(mx.__file__).parent / "certify"
ORDER = ("models", "spectrum", "schema", "scaling", "certificate", "modal", "lmi", "api")


def _relative_imports(module):
    """Names of the certify modules that ``module`` imports (anywhere in the file)."""
    out = set()
    for node in ast.walk(ast.parse((PKG / f"{module}.py").read_text())):
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            out |= {node.module} if node.module else {a.name for a in node.names}
    return out


@pytest.mark.parametrize("module", ORDER)
def test_certify_modules_import_only_lower_ones(module):
    lower = set(ORDER[:ORDER.index(module)])
    assert _relative_imports(module) <= lower, (module, _relative_imports(module) - lower)


def test_a_registered_backend_is_selected_by_name():
    # a closed-form backend added as a class, with no edit to certify_dense
    calls = []

    @lmi.register_backend("TEST_COUNTING")
    class Counting(lmi.ClosedFormLyapunov):
        def solve_at(self, sn):
            calls.append(sn)
            return super().solve_at(sn)

    try:
        orbit = mx.Orbit(radius=6800e3)
        eq = mx.chain_equilibrium([1000.0, 1000.0, 1000.0], [10.0, 10.0], orbit)
        kp, kd = 1.5 * mx.critical_gain(eq), orbit.n
        A, B = mx.inplane_matrices(eq, 0.0, 0.0)
        K = pd_gain_matrix(np.full(3, kp), np.full(3, kd))
        sigma = 0.5 * -np.linalg.eigvals(A + B @ K).real.max()   # half the true rate
        cert = lmi.certify_dense([A], [B], K, Scaling.for_equilibrium(eq), sigma,
                                 solver="test-counting", problem=_problem(eq))
        assert cert.solver == "TEST_COUNTING" and cert.verify()
        assert calls == [pytest.approx(sigma / orbit.n, rel=1e-15)]   # one fixed rate
        assert cert.decay_rate == pytest.approx(sigma, rel=1e-15)
        with pytest.raises(mx.InputError, match="solver = 'TEST_COUNTING' solves the single"):
            lmi.check_solver("TEST_COUNTING", 12, allow_closed_form=False)
    finally:
        del lmi.BACKENDS["TEST_COUNTING"]
