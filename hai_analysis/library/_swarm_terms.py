"""The swarm's detection and cohesion outputs ``Ya`` as functions of the agents' positions.

For the paper's example (§IV, :func:`~hai_analysis.library.search_and_rescue`)
with ``n_a`` agents at positions ``X_i`` (rows of an ``n_a x 2`` SX matrix) and
``n_s`` survivors at fixed positions ``Xs_j``::

    detect_j = 1 - tanh(Σ_i σ(|Xs_j - X_i|))                    (j = 1..n_s)
    cohesion = Σ_j (-1 + σ(0) + Σ_{i≠j} σ(|X_i - X_j|)) / (n_a (n_a - 1))

(the ``i = j`` term ``σ(|X_j - X_j|)`` is the constant ``σ(0)``; the norm is
never taken of the exact zero, whose derivative would be NaN).  Two
constructions of the same expressions:

``"pairwise"``
    Python loops over agents and ordered agent pairs, one ``norm_2`` per pair:
    the original graph, kept bit for bit so that the model fingerprints of
    stored certificates do not change.  Its Python cost grows as about
    ``n_a^1.7`` (the whole loop: 0.9 s to build at 64 agents, 2.2 s at 100,
    20 s at 300, over 120 s at 1,000).
``"vectorised"``
    Matrix form: the agent/survivor offsets as ``n_a x n_s`` matrices
    (``repmat`` of the coordinate columns), and the unordered pairs
    ``i < j`` gathered by index vectors (:func:`numpy.triu_indices`), each
    distance once, counted twice by symmetry (``|X_i - X_j| = |X_j - X_i|``
    exactly in floating point).  Half the SX nodes of the pairwise graph, the
    same values up to rounding (summation order), built in C++ (the whole
    loop: 0.1 s at 100 agents, 1.5 s at 300, 12 s at 1,000, where most of
    the time is the loop's compiled Functions, not these terms: 1.5 s).

``"auto"`` is pairwise up to :data:`PAIRWISE_MAX_AGENTS` agents and vectorised
above.
"""

from __future__ import annotations

from typing import Callable

import casadi as ca
import numpy as np

from .._errors import ParameterError

__all__ = ["ASSEMBLIES", "PAIRWISE_MAX_AGENTS", "LEGACY_ASSEMBLY", "resolve_assembly", "swarm_outputs",
           "pairwise_terms", "vectorised_terms"]

#: The accepted values of ``SearchRescueConfig.assembly``.
ASSEMBLIES = ("auto", "pairwise", "vectorised")
#: ``assembly="auto"`` builds pairwise up to this many agents, vectorised above.  Every stored
#: certificate (10 agents) and the model-file twin keep their fingerprints; building the whole loop
#: pairwise takes 0.24 s at 32 agents, 0.9 s at 64, 3.3 s at 128 and 7.2 s at 200 (vectorised: 0.03,
#: 0.07, 0.22, 0.52 s; measured on a shared 2-CPU machine), so the original graph is kept where
#: building it costs under a second.
PAIRWISE_MAX_AGENTS = 64
#: ``assembly`` of a certificate record written before the setting existed: every model was then built
#: pair by pair, so its fingerprint is that of ``"pairwise"`` at any size.
LEGACY_ASSEMBLY = "pairwise"

Sigma = Callable[[object], ca.SX]


def resolve_assembly(assembly: str, n_agents: int) -> str:
    """The construction ``"pairwise"`` or ``"vectorised"`` that ``assembly`` selects at ``n_agents``.

    Parameters
    ----------
    assembly : {"auto", "pairwise", "vectorised"}
        The configured construction.
    n_agents : int
        Swarm size ``n_a``.

    Returns
    -------
    str
        ``"pairwise"`` or ``"vectorised"``.

    Raises
    ------
    ParameterError
        If ``assembly`` is not one of :data:`ASSEMBLIES`.

    Examples
    --------
    >>> resolve_assembly("auto", 10), resolve_assembly("auto", 1000)
    ('pairwise', 'vectorised')
    """
    if assembly not in ASSEMBLIES:
        raise ParameterError(f"assembly must be one of {ASSEMBLIES}; got {assembly!r}")
    if assembly == "auto":
        return "pairwise" if n_agents <= PAIRWISE_MAX_AGENTS else "vectorised"
    return assembly


def pairwise_terms(pos: ca.SX, survivors: np.ndarray, sigma: Sigma) -> tuple[list, ca.SX]:
    """Detection and cohesion built agent by agent and pair by pair (the original graph).

    Parameters
    ----------
    pos : casadi.SX, shape (n_a, 2)
        Agent positions, row ``i`` = agent ``i``.
    survivors : numpy.ndarray, shape (n_s, 2)
        Survivor positions.
    sigma : callable
        The smooth indicator ``σ``, elementwise on SX or a float.

    Returns
    -------
    detect : list of casadi.SX
        ``n_s`` scalars ``detect_j``.
    cohesion : casadi.SX
        The scalar cohesion.
    """
    na, ns = pos.size1(), len(survivors)
    detect = []
    for j in range(ns):
        dist = [ca.norm_2(pos[i, :].T - ca.DM(survivors[j])) for i in range(na)]
        detect.append(1.0 - ca.tanh(sum(sigma(d) for d in dist)))
    self_term = sigma(0.0)  # σ(|X_j - X_j|) = σ(0), kept symbolic-free of the norm at 0
    cohesion = sum(-1.0 + self_term + sum(sigma(ca.norm_2(pos[i, :].T - pos[j, :].T)) for i in range(na) if i != j)
                   for j in range(na)) / (na * (na - 1))
    return detect, cohesion


def vectorised_terms(pos: ca.SX, survivors: np.ndarray, sigma: Sigma) -> tuple[ca.SX, ca.SX]:
    """Detection and cohesion in matrix form (no Python loop over agents or pairs).

    Parameters
    ----------
    pos : casadi.SX, shape (n_a, 2)
        Agent positions, row ``i`` = agent ``i``.
    survivors : numpy.ndarray, shape (n_s, 2)
        Survivor positions.
    sigma : callable
        The smooth indicator ``σ``, elementwise on SX or a float.

    Returns
    -------
    detect : casadi.SX, shape (n_s, 1)
        ``detect_j``.
    cohesion : casadi.SX
        The scalar cohesion, ``(n_a (σ(0) - 1) + 2 Σ_{i<j} σ(|X_i - X_j|)) / (n_a (n_a - 1))``.
    """
    na, ns = pos.size1(), len(survivors)
    x, y = pos[:, 0], pos[:, 1]
    surv = np.asarray(survivors, dtype=float).reshape(ns, 2)
    dx = ca.repmat(x, 1, ns) - ca.repmat(ca.DM(surv[:, 0]).T, na, 1)   # n_a x n_s
    dy = ca.repmat(y, 1, ns) - ca.repmat(ca.DM(surv[:, 1]).T, na, 1)
    detect = (1.0 - ca.tanh(ca.sum1(sigma(ca.sqrt(dx * dx + dy * dy))))).T
    first, second = (idx.tolist() for idx in np.triu_indices(na, 1))    # the pairs i < j, never i == j
    px, py = x[first] - x[second], y[first] - y[second]
    pairs = ca.sum1(sigma(ca.sqrt(px * px + py * py)))
    cohesion = (na * (-1.0 + sigma(0.0)) + 2.0 * pairs) / (na * (na - 1))
    return detect, cohesion


def swarm_outputs(pos: ca.SX, survivors, sigma: Sigma, assembly: str = "auto") -> ca.SX:
    """``Ya = [detect_1..n_s, cohesion]`` by the construction ``assembly`` selects.

    Parameters
    ----------
    pos : casadi.SX, shape (n_a, 2)
        Agent positions, row ``i`` = agent ``i`` (``n_a >= 2``).
    survivors : array_like, shape (n_s, 2)
        Survivor positions.
    sigma : callable
        The smooth indicator ``σ``, elementwise on SX or a float.
    assembly : {"auto", "pairwise", "vectorised"}
        See :func:`resolve_assembly`.

    Returns
    -------
    casadi.SX, shape (n_s + 1, 1)

    Examples
    --------
    >>> import casadi as ca
    >>> pos = ca.reshape(ca.SX.sym("X", 6), 2, 3).T
    >>> sigma = lambda d: 0.5 * (1.0 - ca.tanh(3.0 * (d - 1.0)))
    >>> f = [ca.Function("Ya", [ca.vec(pos.T)], [swarm_outputs(pos, [[0.0, 1.0]], sigma, a)])
    ...      for a in ("pairwise", "vectorised")]
    >>> x = [0.0, 0.0, 1.0, 0.0, 0.0, 2.0]
    >>> bool(abs(f[0](x) - f[1](x)).full().max() < 1e-14)
    True
    """
    survivors = np.asarray(survivors, dtype=float)
    if resolve_assembly(assembly, pos.size1()) == "pairwise":
        detect, cohesion = pairwise_terms(pos, survivors, sigma)
        return ca.vertcat(*detect, cohesion)
    detect, cohesion = vectorised_terms(pos, survivors, sigma)
    return ca.vertcat(detect, cohesion)
