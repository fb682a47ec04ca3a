"""Screening a chunk's grid points for events: where is ``psi >= 0`` first?

The screen only has to find the first grid point with ``psi >= 0``; the
event locator gets exact values of ``psi`` at the ends of that grid
interval from the simulator.  So a point is evaluated with the terms of its
*open* timer groups only (:mod:`._timers`): a closed group's terms are
``< 0`` there, so the maximum of the open terms is ``>= 0`` exactly when
``psi`` is, and equals ``psi`` wherever it is ``>= 0``.  Points with every
group closed are not evaluated at all.  The values returned are therefore
exact at events and some negative number (``-inf`` if not evaluated)
elsewhere; a guard that is undefined (nan) where its timer group is closed
is not seen there.

One mission (:meth:`Screener.chunk`) is screened block by block of
:data:`~._compiled.PSI_BLOCK` points, with the screen of the groups open
anywhere in the block, stopping at the first block with an event; a batch
(:meth:`Screener.batch`) goes in waves of :data:`BATCH_WAVE` grid points:
it sorts the open points of the wave of every mission still screening by
their set of open groups and evaluates each set in mapped, threaded calls;
a mission stops screening after the wave that holds its first event.
"""

from __future__ import annotations

import numpy as np

from ._compiled import PSI_BLOCK, CompiledSystem
from ._fastcall import FastCall

__all__ = ["BATCH_WAVE", "BATCH_WIDTHS", "Screener"]

#: Grid points per wave of the batch screen (missions with an event leave after their wave).
BATCH_WAVE = 2 * PSI_BLOCK
#: Point counts of the batch screen's mapped calls: the smallest that holds
#: what is left, else the largest (so padding wastes little on small batches).
BATCH_WIDTHS = (16, 64, 256)


class Screener:
    """The screening calls of one compiled system in one thread.

    Parameters
    ----------
    compiled : CompiledSystem
        The system's compiled Functions.
    """

    def __init__(self, compiled: CompiledSystem) -> None:
        self._c = compiled
        self._calls: dict[tuple, FastCall] = {}
        self._block = min(PSI_BLOCK, compiled.grid.size)

    def _call(self, mask: tuple[bool, ...], size: int, threads: int, shared_p: bool) -> FastCall:
        key = (mask, size, threads, shared_p)
        call = self._calls.get(key)
        if call is None:
            call = self._calls[key] = FastCall(self._c.screen_map(mask, size, threads, shared_p), check=not self._c.is_sx)
        return call

    def open_groups(self, xs: np.ndarray, p: np.ndarray) -> np.ndarray:
        """``(N, n_groups)``: the open timer groups at each row of ``xs`` (one always-open group without gates)."""
        gates = self._c.gates
        if gates is None:
            return np.ones((xs.shape[0], 1), dtype=bool)
        return gates.open_groups(xs, p)

    def chunk(self, grid_t: np.ndarray, xs: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Screen values on one mission's chunk, up to the first block with an event (or a nan)."""
        n, size = grid_t.size, self._block
        out = np.full(n, -np.inf)
        open_ = self.open_groups(xs, p)
        n_blocks = -(-n // size)
        padded = np.zeros((n_blocks * size, open_.shape[1]), dtype=bool)
        padded[:n] = open_
        block_masks = padded.reshape(n_blocks, size, -1).any(axis=1)
        for b in np.flatnonzero(block_masks.any(axis=1)):
            b0 = int(b) * size
            b1 = min(b0 + size, n)
            call = self._call(tuple(block_masks[b].tolist()), size, 1, True)
            t_arg, x_arg = call.args[0], call.args[1].reshape(size, -1)
            t_arg[: b1 - b0], x_arg[: b1 - b0] = grid_t[b0:b1], xs[b0:b1]
            if b1 - b0 < size:  # pad a short last block
                t_arg[b1 - b0 :], x_arg[b1 - b0 :] = grid_t[b1 - 1], xs[b1 - 1]
            call.args[2][:] = p
            call.evaluate()
            block = out[b0:b1] = call.res[0][: b1 - b0]
            if not block.max() < 0:  # an event (>= 0) or a nan
                break
        return out

    def batch(self, grid_all: np.ndarray, xs_all: np.ndarray, params: np.ndarray, threads: int) -> np.ndarray:
        """Screen values on the chunks of a batch: ``grid_all (B, N)``, ``xs_all (B, N, n_x)``, ``params (B, n_p)``.

        In waves of :data:`BATCH_WAVE` grid points: a mission leaves the
        screen after the wave that holds its first event (or a nan).
        """
        n_missions, n_grid, n_x = xs_all.shape
        xs_flat, grid_flat = xs_all.reshape(-1, n_x), grid_all.reshape(-1)
        open_ = np.concatenate([self.open_groups(xs_all[k], params[k]) for k in range(n_missions)])
        n_groups = open_.shape[1]
        codes = (open_ @ (1 << np.arange(n_groups))).reshape(n_missions, n_grid)
        out = np.full((n_missions, n_grid), -np.inf)
        out_flat = out.reshape(-1)
        screening = np.ones(n_missions, dtype=bool)
        for w0 in range(0, n_grid, BATCH_WAVE):
            w1 = min(w0 + BATCH_WAVE, n_grid)
            wave = np.zeros_like(codes)
            wave[screening, w0:w1] = codes[screening, w0:w1]
            flat_codes = wave.reshape(-1)
            for code in np.unique(flat_codes[flat_codes > 0]):
                mask = tuple(bool(int(code) >> g & 1) for g in range(n_groups))
                self._evaluate(mask, np.flatnonzero(flat_codes == code), grid_flat, xs_flat, params, n_grid,
                               threads, out_flat)
            block = out[:, w0:w1]
            screening &= ~(np.any(block >= 0, axis=1) | np.any(np.isnan(block), axis=1))
            if not screening.any():
                break
        return out

    def _evaluate(self, mask: tuple[bool, ...], points: np.ndarray, grid_flat: np.ndarray, xs_flat: np.ndarray,
                  params: np.ndarray, n_grid: int, threads: int, out_flat: np.ndarray) -> None:
        """The screen of ``mask`` at the flat ``points`` of a batch, in calls of the widths of :data:`BATCH_WIDTHS`."""
        n_x = xs_flat.shape[1]
        b0 = 0
        while b0 < points.size:
            left = points.size - b0
            width = next((w for w in BATCH_WIDTHS if w >= left), BATCH_WIDTHS[-1])
            call = self._call(mask, width, threads, False)
            n_take = min(width, left)
            take = points[np.minimum(np.arange(b0, b0 + width), points.size - 1)]  # pad the last call
            call.args[0][:] = grid_flat[take]
            call.args[1].reshape(width, n_x)[:] = xs_flat[take]
            call.args[2].reshape(width, -1)[:] = params[take // n_grid]
            call.evaluate()
            out_flat[take[:n_take]] = call.res[0][:n_take]
            b0 += width
