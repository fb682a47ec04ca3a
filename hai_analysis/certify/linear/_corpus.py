"""Canonical linear ZOH loops: classic examples with known limits and a seeded random corpus."""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_continuous_are

from ..._errors import ParameterError
from ._loop import LinearLoop

__all__ = ["classic_loops", "random_loop", "linear_corpus"]

#: State dimensions of the random corpus.
CORPUS_MIN_STATES, CORPUS_MAX_STATES = 2, 8
#: Input dimensions of the random corpus.
CORPUS_MAX_INPUTS = 3


def classic_loops() -> dict[str, LinearLoop]:
    """Examples from the literature whose data we are sure of.

    * ``tabuada2007``: Tabuada, IEEE TAC 52(9) 2007 (also ETCetera);
      periodic limit about 0.595 s.
    * ``zhang2001``: ``x' = [[0, 1], [0, -0.1]] x + [0; 0.1] u``,
      ``u = -[3.75, 11.5] x`` (Zhang, Branicky, Phillips 2001; Fridman 2010):
      periodic limit 1.729 s, a standard aperiodic-sampling benchmark.

    The batch reactor (Walsh et al.; Carnevale et al.) is not included: it
    uses a dynamic output-feedback PI controller that :class:`LinearLoop`
    (static ``u = K (C x + e)``) does not represent.
    """
    return {
        "tabuada2007": LinearLoop([[0, 1], [-2, 3]], [[0], [1]], [[1, -4]], name="tabuada2007"),
        "zhang2001": LinearLoop([[0, 1], [0, -0.1]], [[0], [0.1]], [[-3.75, -11.5]], name="zhang2001"),
    }


def random_loop(rng: np.random.Generator, n_states: int, n_inputs: int, name: str = "random") -> LinearLoop:
    """Gaussian ``A``, ``B`` with LQR gain (``Q = I``, ``R = I``): ``K = -B' X`` (closed loop Hurwitz)."""
    A = rng.normal(size=(n_states, n_states))
    B = rng.normal(size=(n_states, n_inputs))
    X = solve_continuous_are(A, B, np.eye(n_states), np.eye(n_inputs))
    return LinearLoop(A, B, -B.T @ X, name=name)


def linear_corpus(n: int = 50, seed: int = 20240601, include_classic: bool = True) -> list[LinearLoop]:
    """Seeded corpus: the classic loops followed by random LQR loops with 2–8 states.

    Parameters
    ----------
    n : int
        Number of random loops.
    seed : int
        Seed of ``np.random.default_rng``.
    include_classic : bool
        Prepend :func:`classic_loops`.

    Examples
    --------
    >>> loops = linear_corpus(3, seed=1)
    >>> [lp.name for lp in loops][:3]
    ['tabuada2007', 'zhang2001', 'random-000']
    """
    if int(n) != n or n < 0:
        raise ParameterError(f"n must be a non-negative integer; got {n!r}")
    rng = np.random.default_rng(seed)
    loops = list(classic_loops().values()) if include_classic else []
    for i in range(int(n)):
        ns = int(rng.integers(CORPUS_MIN_STATES, CORPUS_MAX_STATES + 1))
        ni = int(rng.integers(1, min(CORPUS_MAX_INPUTS, ns) + 1))
        loops.append(random_loop(rng, ns, ni, name=f"random-{i:03d}"))
    return loops
