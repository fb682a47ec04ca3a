"""Certificate engine: certified minimum inter-sample times for sampled loops.

The general pipeline: any :class:`~hai_analysis.loop.ClosedLoop` +
:class:`CertificationProblem` + :class:`CertifySettings` -> :func:`certify`
-> :class:`SmallGainCertificate` (two samplers) or :class:`Certificate`
(one sampler); :func:`certify_two_timer` -> :class:`TwoTimerCertificate` (two
samplers, one Lyapunov function of both timers, no small gain); any certificate + its loop -> :func:`verify_certificate` ->
:class:`VerificationReport`; files through :func:`load_certificate`.
Linear ZOH loops given as matrices: :class:`LinearLoop` +
:func:`certify_linear` -> :class:`Certificate`.  See ``docs/certify.md``.
"""

from .linear._certificate import FORMAT_VERSION, SCHEMA_PATH, Certificate
from .linear._certify import certify_linear, emulation_data
from .linear._corpus import classic_loops, linear_corpus, random_loop
from .linear._hinf import hinf_bound, hinf_norm
from .linear._hinf_verify import HinfBound
from .linear._lmi import bounded_real_gamma, certify_brl
from .linear._loop import LinearLoop
from .linear._periodic import discretised_loop_matrix, exact_periodic_limit
from ._smallgain import LinearSmallGain, check_sandwich
from .core._status import CVXPY_STATUS_TABLE, CertificateStatus, Margin
from .linear._tau import closed_form_tau, phi_ode_tau
from .linear._tight import tight_feasible, tight_tau
from .core import Check, VerificationReport
from .linear._verify import verify
from ._sg_certificate import SmallGainCertificate
from ._two_block import LinearBlock, UncertainInput, best_block, small_gain, solve_block
from ._rescale import rescale_blocks
from ._problem import BlockContext, BlockCoordinates, BlockData, CertificationProblem, CertifySettings, equilibrium_of
from ._dense import dense_blocks, problem_blocks
from ._lyapunov import BlockLyapunov, CertificateLyapunov
from ._linear_extract import linear_loop_from, linear_loop_of
from ._linearise import Reduction, linearise, manifold_defect
from ._interval import deviation_norm_bound, enclose, jacobian_enclosure
from ._pipeline import certify
from ._verify_general import verify_certificate
from ._kinds import CERTIFICATE_KINDS, KINDS, CertificateKind, load_certificate, register_kind
from ._two_timer import TwoTimerLMI, TwoTimerSystem
from ._tt_certificate import TwoTimerCertificate
from ._tt_lyapunov import TwoTimerLyapunov
from ._tt_pipeline import certify_two_timer
from ._auto import certify_auto
from ._tt_verify import verify_two_timer
from .linear._lifted_coords import LiftedCoordinates
from .linear._tight import TIGHT_FULL_GRID_MAX_ROWS, TIGHT_MAX_ROWS, default_segments, reduced_rows
from .core import NumericalError
from .linear._resources import ResourceEstimate, available_memory, estimate_linear_cost, format_bytes, parse_memory

__all__ = [
    "FORMAT_VERSION", "SCHEMA_PATH", "Certificate", "certify_linear", "emulation_data", "classic_loops",
    "linear_corpus", "random_loop", "hinf_norm", "hinf_bound", "HinfBound", "bounded_real_gamma", "certify_brl", "LinearLoop",
    "discretised_loop_matrix", "exact_periodic_limit", "LinearSmallGain", "check_sandwich",
    "CVXPY_STATUS_TABLE", "CertificateStatus", "Margin", "closed_form_tau", "phi_ode_tau",
    "tight_feasible", "tight_tau", "Check", "VerificationReport", "verify",
    "SmallGainCertificate", "LinearBlock", "UncertainInput", "best_block", "small_gain", "solve_block",
    "BlockContext", "BlockCoordinates", "BlockData", "CertificationProblem", "CertifySettings", "certify",
    "deviation_norm_bound", "enclose", "jacobian_enclosure", "verify_certificate",
    "CERTIFICATE_KINDS", "KINDS", "CertificateKind", "register_kind", "load_certificate", "equilibrium_of", "dense_blocks", "problem_blocks", "BlockLyapunov",
    "CertificateLyapunov", "linear_loop_from", "linear_loop_of", "Reduction", "linearise", "manifold_defect",
    "TwoTimerLMI", "TwoTimerSystem", "TwoTimerCertificate", "TwoTimerLyapunov", "certify_two_timer",
    "verify_two_timer", "certify_auto", "rescale_blocks", "LiftedCoordinates", "TIGHT_FULL_GRID_MAX_ROWS", "TIGHT_MAX_ROWS", "default_segments", "reduced_rows", "NumericalError",
    "ResourceEstimate", "available_memory", "estimate_linear_cost", "format_bytes", "parse_memory",
]
