"""momex reproduce certifies each gain of the paper's problem files.

Reference: the exact stable-gain set of the foundation (stable_gains) and the
eigenvalues of the full closed-loop model; a certificate must exist exactly where
they say the loop is (marginally) stable.
"""

from pathlib import Path

import numpy as np

import momex_opt as mx
from momex_opt.problems import load_problem
from momex_opt.reproduce import gain_certificates

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


def test_certified_exactly_where_the_exact_analysis_says_stable(tmp_path):
    seen = 0
    for f in ("eq45_two_craft.toml", "eq47_five_craft.toml"):
        p = load_problem(PROBLEMS / f)
        eq = p.equilibrium
        rows = gain_certificates(p, tmp_path)
        sets = mx.stable_gains(eq, kd=p.kd)
        for kp, row in zip(p.kp, rows):
            A, _ = mx.inplane_matrices(eq, kp, p.kd)
            growing = np.linalg.eigvals(A / eq.n).real.max() > 1e-6
            stable = any(lo < kp < hi for lo, hi in sets)
            assert stable != growing
            assert row["certified"] == stable
            if stable:
                # kd = 0: marginal stability only, no decay rate claimed
                assert row["kind"] == "lyapunov" and row["decay_rate_per_s"] == 0.0
                cert = mx.Certificate.load(tmp_path / row["file"])
                assert cert.verify()
                seen += 1
            else:
                assert "unstable" in row["reason"]
    assert seen == 3   # 4.01 and 8 n^2 (pair), 13.01 n^2 (five craft)
