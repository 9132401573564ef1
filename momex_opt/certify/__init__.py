"""Stability certificates for the linearized in-plane motion, re-checked in numpy.

``certify`` / ``certify_model`` / ``certify_robust`` / ``synthesize_gains`` build
certificates (cvxpy and a conic solver for the LMI routes, imported lazily; plain
numpy for the modal route of uniform gains); :class:`Certificate` stores one, saves
and loads it as JSON, and :meth:`Certificate.verify` re-checks it with numpy alone,
so verifying needs no cvxpy.

Modules, from the bottom up (each imports only those before it): :mod:`.models`
(PD gain matrices, modal blocks, coupling: pure model pieces), :mod:`.spectrum`
(rigorous enclosures of the coupling eigenvalues, O(N) memory), :mod:`.schema` (the
strict file schema), :mod:`.scaling`
(nondimensionalization), :mod:`.certificate` (object, checks), :mod:`.modal` (modal
blocks), :mod:`.lmi` (LMIs and the registry of analysis backends), :mod:`.api` (entry
points). The commands ``momex certify`` / ``momex verify`` live in :mod:`momex_opt.cli`.
"""

from ..exceptions import CertificateError, NotCertifiable, NotStabilizable, SolverNotAvailable
from .certificate import Certificate, model_hash, verify_file
from .scaling import Scaling
from .api import (certify, certify_model, certify_robust, full_gain, min_certified_gain,
                  synthesize_gains)

__all__ = ["Certificate", "CertificateError", "NotCertifiable", "NotStabilizable",
           "Scaling", "SolverNotAvailable", "certify", "certify_model", "certify_robust",
           "full_gain", "min_certified_gain", "model_hash", "synthesize_gains", "verify_file"]
