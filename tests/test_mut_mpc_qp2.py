"""The compiled QP records how long its formulation took (mutation survivors of issue
13, momex_opt.mpc.qp ``compile_qp_73/86/96``): a duration in seconds, positive and no
longer than the call, measured around the call here.
"""

import time

import numpy as np

from momex_opt.mpc import QPSpec, compile_qp


def test_build_time_is_the_duration_of_the_compilation():
    spec = QPSpec(A=np.eye(2), B=np.eye(2), horizon=3, Q=np.eye(2), R=np.eye(2), P=None,
                  thrust=np.arange(2), nsats=1)
    t0 = time.perf_counter()
    qp = compile_qp(spec)
    wall = time.perf_counter() - t0
    assert isinstance(qp.build_time, float)
    assert 0.0 < qp.build_time <= wall
