"""The exact sampled map of a ZOH loop, for tests that check a claim independently of the method's code."""

import numpy as np
from scipy.linalg import expm


def sampled_map(loop, h):
    """``Gamma(h) = e^{Ah} + (int_0^h e^{As} ds) B K C`` from one exponential of ``[[A, B], [0, 0]] h``."""
    n, m = loop.n_states, loop.B.shape[1]
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = loop.A, loop.B
    E = expm(M * h)
    return E[:n, :n] + E[:n, n:] @ loop.K @ loop.C
