"""Linear sampled-data loop ``x' = A x + B u``, ``u = K (C x + e)`` through a ZOH sampler."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..._errors import ModelDimensionError, ParameterError
from ..._input import is_number, load_data
from ..core import FLOAT, Algebra

__all__ = ["LinearLoop", "MAX_FILE_DIM"]

_FILE_KEYS = {"A", "B", "K", "C", "name"}
#: Largest dimension (rows or columns) of any matrix in a loop file, so at most this many states, inputs
#: and outputs: a bound on what reading a file may cost, checked before the matrices are built.  What a
#: certification may cost is decided from the loop's size before any solve, by the estimate of
#: :mod:`~hai_analysis.certify.linear._resources` against ``--max-memory`` (a 60-state loop is certified by the lifted
#: method from the CLI; a 200-state loop is read, and refused by the estimate on a machine without the memory).
MAX_FILE_DIM = 200
#: What a loop file is, as named in the messages of :meth:`LinearLoop.from_file`.
LOOP_FILE = "a loop file (JSON or TOML with matrices A, B, K and optional C, name)"


def _check_entries(value, key: str, limit: int | None) -> None:
    """Every entry a number (never a string or a boolean); with ``limit``, at most ``limit`` rows and columns."""
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "iuf":
            raise ParameterError(f"'{key}' has entries of type {value.dtype}; give a matrix of numbers")
        return
    if is_number(value):
        return
    if not isinstance(value, (list, tuple)):
        raise ParameterError(f"'{key}' is {type(value).__name__} {value!r}; give a matrix of numbers "
                             f"(list of rows), e.g. {key} = [[0.0, 1.0]]")
    if limit is not None and len(value) > limit:
        raise ParameterError(f"'{key}' has {len(value)} rows, above the limit of {limit} for a loop file "
                             f"(hai_analysis.certify.linear._loop.MAX_FILE_DIM). Fix: give a loop of at most {limit} "
                             "states, inputs and outputs")
    for i, row in enumerate(value):
        entries = row if isinstance(row, (list, tuple, np.ndarray)) else [row]
        if limit is not None and len(entries) > limit:
            raise ParameterError(f"'{key}[{i}]' has {len(entries)} columns, above the limit of {limit} for a loop "
                                 f"file (MAX_FILE_DIM). Fix: give a loop of at most {limit} states, inputs and "
                                 "outputs")
        for j, v in enumerate(entries):
            if isinstance(v, (list, tuple, np.ndarray)):
                continue          # more than two dimensions: reported by _matrix as not 2-D
            if not is_number(v):
                at = f"{key}[{i}][{j}]" if entries is row else f"{key}[{i}]"
                raise ParameterError(f"'{at}' is the {type(v).__name__} {v!r}, not a number. Fix: write numbers "
                                     "without quotes (0, 1.5, -2e-3); booleans are not numbers")


def _matrix(value, key: str, limit: int | None = None) -> np.ndarray:
    _check_entries(value, key, limit)
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ParameterError(f"'{key}' must be a matrix of numbers (list of rows of equal length); {exc}") from None
    if arr.ndim == 1:
        arr = arr.reshape(-1, 1) if key == "B" else arr.reshape(1, -1)
    if arr.ndim != 2:
        raise ModelDimensionError(f"'{key}' must be 2-D (list of rows); got {arr.ndim}-D")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"'{key}' contains NaN or inf; give finite numbers")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class LinearLoop:
    """Plant ``x' = A x + B u`` with ``u = K (y + e)``, ``y = C x`` held by a ZOH sampler.

    The sampling error is ``e = y(t_k) - y(t)``; a sample resets it to zero
    (``lambda = 0``).  With ``xi = [x; e]`` the loop flows as ``xi' = F xi``
    and jumps as ``xi+ = J xi``.

    Parameters
    ----------
    A, B, K : array_like
        Plant (n x n, n x m) and gain (m x p).
    C : array_like, optional
        Measured output (p x n); identity (state feedback) if omitted.
    name : str
        Label used in reports.

    Examples
    --------
    >>> loop = LinearLoop([[0, 1], [-2, 3]], [[0], [1]], [[1, -4]], name="tabuada2007")
    >>> loop.n_states, loop.n_outputs
    (2, 2)
    """

    A: np.ndarray
    B: np.ndarray
    K: np.ndarray
    C: np.ndarray | None = None
    name: str = "loop"

    def __post_init__(self) -> None:
        A, B, K = _matrix(self.A, "A"), _matrix(self.B, "B"), _matrix(self.K, "K")
        n = A.shape[0]
        if A.shape != (n, n):
            raise ModelDimensionError(f"'A' must be square; got shape {A.shape}")
        if B.shape[0] != n:
            raise ModelDimensionError(f"'B' must have {n} rows (one per state of A); got shape {B.shape}")
        C = _matrix(np.eye(n) if self.C is None else self.C, "C")
        if C.shape[1] != n:
            raise ModelDimensionError(f"'C' must have {n} columns (one per state); got shape {C.shape}")
        if K.shape != (B.shape[1], C.shape[0]):
            raise ModelDimensionError(
                f"'K' must be {B.shape[1]} x {C.shape[0]} (inputs of B x outputs of C); got shape {K.shape}"
            )
        for key, val in (("A", A), ("B", B), ("K", K), ("C", C)):
            object.__setattr__(self, key, val)

    # --- construction from data -------------------------------------------------------------
    @classmethod
    def from_dict(cls, data: dict, *, max_dim: int | None = None) -> "LinearLoop":
        """Build from a mapping with keys ``A``, ``B``, ``K`` and optional ``C``, ``name`` (data of a loop file).

        Entries must be numbers (a string such as ``"0"`` or a boolean is refused, not coerced).  With
        ``max_dim`` (loop files: :data:`MAX_FILE_DIM`) no matrix may have more rows or columns; checked
        before any work.  A certificate's own loop is read without the limit.

        Raises
        ------
        ParameterError, ModelDimensionError
            Naming the key (and the entry) and the fix.
        """
        if not isinstance(data, dict):
            raise ParameterError("a loop description must be a mapping with keys A, B, K (optional C, name)")
        unknown = set(data) - _FILE_KEYS
        if unknown:
            raise ParameterError(f"unknown key(s) {sorted(unknown)}; allowed keys are {sorted(_FILE_KEYS)}")
        for key in ("A", "B", "K"):
            if data.get(key) is None:
                what = "missing key" if key not in data else "null value of key"
                raise ParameterError(f"{what} '{key}'; give it as a list of rows, e.g. {key} = [[0.0, 1.0]]")
        name = data.get("name", "loop")
        if not isinstance(name, str):
            raise ParameterError(f"'name' is the {type(name).__name__} {name!r}; write it as a string, e.g. "
                                 'name = "my loop"')
        mats = {k: _matrix(data[k], k, max_dim) for k in ("A", "B", "K", "C") if data.get(k) is not None}
        return cls(mats["A"], mats["B"], mats["K"], mats.get("C"), name)

    @classmethod
    def from_file(cls, path: str | Path) -> "LinearLoop":
        """Read a loop from a JSON or TOML data file (data only; nothing is evaluated).

        The file goes through the input layer (:mod:`hai_analysis._input`: size and nesting limits,
        duplicate keys refused) and then :meth:`from_dict`; every error names the file.

        Raises
        ------
        ParameterError, ModelDimensionError
            Naming the file, the key and the fix.

        Examples
        --------
        >>> import tempfile, os
        >>> p = os.path.join(tempfile.mkdtemp(), "loop.toml")
        >>> _ = open(p, "w").write('A = [[0, 1], [-2, 3]]\\nB = [[0], [1]]\\nK = [[1, -4]]\\n')
        >>> LinearLoop.from_file(p).n_states
        2
        """
        data = load_data(path, expected=LOOP_FILE)
        try:
            return cls.from_dict(data, max_dim=MAX_FILE_DIM)
        except (ParameterError, ModelDimensionError) as exc:
            raise type(exc)(f"{path}: {exc}") from None

    def to_dict(self) -> dict:
        """Plain-data form (lists of floats), the inverse of :meth:`from_dict`."""
        return {"name": self.name, "A": self.A.tolist(), "B": self.B.tolist(),
                "K": self.K.tolist(), "C": self.C.tolist()}

    # --- derived quantities -------------------------------------------------------------------
    @property
    def n_states(self) -> int:
        """Dimension of the plant state ``x``."""
        return self.A.shape[0]

    @property
    def n_outputs(self) -> int:
        """Dimension of the sampled output ``y = C x`` (and of the error ``e``)."""
        return self.C.shape[0]

    @property
    def closed_loop_matrix(self) -> np.ndarray:
        """``A + B K C`` (the loop without sampling)."""
        return self.A + self.B @ self.K @ self.C

    def flow_matrix(self, alg: Algebra = FLOAT):
        """``F`` with ``d/dt [x; e] = F [x; e]`` between samples (in ``alg``: exact from the stored A, B, K, C)."""
        acl, bk, cacl, cbk = self.emulation_matrices(alg)
        return alg.block([[acl, bk], [-cacl, -cbk]])

    def emulation_matrices(self, alg: Algebra = FLOAT):
        """``(A + BKC, BK, C (A + BKC), C B K)`` in the algebra ``alg`` (floats, or exactly from the stored data)."""
        if alg is FLOAT:
            acl, bk = self.closed_loop_matrix, self.B @ self.K
            return acl, bk, self.C @ acl, self.C @ bk
        A, B, K, C = (alg.mat(M) for M in (self.A, self.B, self.K, self.C))
        bk = B @ K
        acl = A + bk @ C
        return acl, bk, C @ acl, C @ bk

    def jump_matrix(self) -> np.ndarray:
        """``J`` with ``[x; e]+ = J [x; e]`` at a sample (``e+ = 0``)."""
        n, p = self.n_states, self.n_outputs
        jmp = np.zeros((n + p, n + p))
        jmp[:n, :n] = np.eye(n)
        return jmp

    def fingerprint(self) -> str:
        """SHA-256 of a canonical serialisation of the matrices (``name`` excluded).

        Floats are written with ``repr`` (exact round trip), so any edit of a
        number changes the fingerprint.
        """
        canon = {k: [[repr(float(v)) for v in row] for row in getattr(self, k)] for k in ("A", "B", "K", "C")}
        canon["sampler"] = "zoh"
        blob = json.dumps(canon, sort_keys=True, separators=(",", ":")).encode()
        return hashlib.sha256(blob).hexdigest()
