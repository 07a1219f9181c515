"""Plain, obviously-correct reference implementations of the Preisach operator (for tests and
benchmarks only; slow by design).

* :class:`RelayGrid` keeps every relay of the grid as a ``+1/-1`` entry of a numpy array and
  switches them with the rule of Mayergoyz (1991), ch. 1: relay ``(i, j)`` (``i >= j``) with
  ``alpha = t[i]``, ``beta = t[j]`` goes up when ``u >= alpha``, down when ``u < beta``, else
  keeps its value; the output is ``sum w * R``. It is vectorized over relays (and a batch), and
  stepped in a Python loop over time.
* :func:`memory_sequence_python` is the memory-sequence algorithm (stack of dominant extrema,
  Everett function summed directly from the weights) in pure Python lists and floats: the
  "pure-Python" baseline of ``benchmarks/hysteresis.py``, written independently of the compiled
  kernel.

Both follow the same threshold convention as :mod:`sim.hysteresis._kernels`.
"""

from __future__ import annotations

import bisect

import numpy as np

__all__ = ["RelayGrid", "memory_sequence_python", "everett_direct"]


class RelayGrid:
    """Relay-grid Preisach operator (numpy over relays, Python loop over time).

    Parameters
    ----------
    thresholds : array_like, shape (N,)
        Strictly increasing relay thresholds ``t``.
    weights : array_like, shape (N, N)
        ``weights[i, j]`` is the weight of the relay with ``alpha = t[i]``, ``beta = t[j]``;
        only ``i >= j`` is used.
    batch : int or None
        Number of independent trajectories (None: one, inputs of shape ``(T,)``).

    Raises
    ------
    ValueError
        ``weights`` is not of shape ``(N, N)``.

    Notes
    -----
    Starts in negative saturation (all relays ``-1``). No validation beyond shapes: this is a
    test oracle, fed by the tests.
    """

    def __init__(self, thresholds, weights, batch=None):
        t = np.asarray(thresholds, dtype=np.float64)
        w = np.asarray(weights, dtype=np.float64)
        n = t.shape[0]
        if w.shape != (n, n):
            raise ValueError(f"weights must have shape ({n}, {n}), got {w.shape}")
        ii, jj = np.tril_indices(n)
        self.alpha = t[ii]
        self.beta = t[jj]
        self.w = w[ii, jj]
        self.batch = batch
        nb = 1 if batch is None else int(batch)
        self.relays = -np.ones((nb, self.w.shape[0]))

    def step(self, u):
        """Advance by one input sample and return the output ``sum w * R``.

        Parameters
        ----------
        u : float or array_like, shape (batch,)
            Input sample (a scalar is broadcast over the batch).

        Returns
        -------
        float or numpy.ndarray, shape (batch,)
            A float when ``batch`` is None, else one output per trajectory.
        """
        ub = np.broadcast_to(np.asarray(u, dtype=np.float64), (self.relays.shape[0],))[:, None]
        up = ub >= self.alpha
        down = ub < self.beta
        self.relays = np.where(up, 1.0, np.where(down, -1.0, self.relays))
        y = self.relays @ self.w
        return float(y[0]) if self.batch is None else y

    def apply(self, u):
        """Outputs for a whole input record, continuing from the current relay states.

        Parameters
        ----------
        u : array_like, shape (T,) or (batch, T)
            Input record (``(T,)`` when ``batch`` is None).

        Returns
        -------
        numpy.ndarray, shape (T,) or (batch, T)
            Output after each sample (calls :meth:`step` per sample).
        """
        u = np.asarray(u, dtype=np.float64)
        if self.batch is None:
            return np.array([self.step(x) for x in u])
        return np.stack([self.step(u[:, k]) for k in range(u.shape[1])], axis=1)


def everett_direct(thresholds, weights, big, small):
    """Everett value ``E(M, m)`` by a direct double loop over the relays.

    The summed weight of the relays ``(i, j)`` with ``small <= j <= i <= big - 1``. With input levels ``#{k: t[k] <= u}``, these are the relays switched up when the input
    rises from level ``m = small`` to level ``M = big``: the gridded Everett function, i.e. the
    density integrated over a triangle of the Preisach half-plane (Mayergoyz 1991, ch. 1).

    Parameters
    ----------
    thresholds : array_like, shape (N,)
        Relay thresholds; unused (the levels already encode them), kept so the signature
        matches the other reference routines.
    weights : array_like, shape (N, N)
        ``weights[i][j]`` is the weight of the relay ``alpha = t[i]``, ``beta = t[j]``; only
        ``i >= j`` is read.
    big, small : int
        Levels ``M`` and ``m`` in ``0..N``. No validation (test oracle).

    Returns
    -------
    float
        The sum (0.0 when ``big <= small``).
    """
    del thresholds  # the levels already encode the thresholds
    total = 0.0
    for i in range(small, big):
        for j in range(small, i + 1):
            total += float(weights[i][j])
    return total


def memory_sequence_python(thresholds, weights, u):
    """Preisach output of input list ``u`` from negative saturation, in pure Python.

    The memory is a list of alternating dominant extrema (as levels ``#{m: t[m] <= u}``); the
    output is ``-W + 2 sum (+-) E(...)`` over consecutive stack entries (Mayergoyz 1991, the
    Everett-function representation; the wiping-out of dominated extrema as in Brokate &
    Sprekels 1996). Everett values are precomputed by direct summation.

    Parameters
    ----------
    thresholds : array_like, shape (N,)
        Strictly increasing relay thresholds ``t``.
    weights : array_like, shape (N, N)
        ``weights[i][j]`` is the weight of the relay ``alpha = t[i]``, ``beta = t[j]``; only
        ``i >= j`` is read.
    u : iterable of float
        Input samples; relay ``(i, j)`` goes up when ``u >= t[i]``, down when ``u < t[j]``
        (the convention of :class:`RelayGrid`).

    Returns
    -------
    list of float
        The output after each input sample; ``W = sum w`` bounds it to ``[-W, W]``.

    Notes
    -----
    No validation (test oracle and benchmark baseline).
    """
    t = [float(x) for x in thresholds]
    n = len(t)
    w = [[float(x) for x in row] for row in np.asarray(weights)]
    # E[M][m] by direct (quadratic per entry) summation, once
    ev = [[0.0] * (n + 1) for _ in range(n + 1)]
    for small in range(n + 1):
        acc = 0.0
        for big in range(small + 1, n + 1):
            i = big - 1
            acc += sum(w[i][small:i + 1])
            ev[big][small] = acc
    total = ev[n][0]
    stack = [0]
    outs = [-total]
    result = []
    for x in u:
        q = bisect.bisect_right(t, float(x))
        c = stack[-1]
        if q != c:
            top_is_max = len(stack) % 2 == 0
            if q > c:
                if top_is_max:
                    stack.pop()
                    outs.pop()
                while len(stack) >= 3 and q >= stack[-2]:
                    del stack[-2:]
                    del outs[-2:]
                outs.append(outs[-1] + 2.0 * ev[q][stack[-1]])
                stack.append(q)
            else:
                if not top_is_max:
                    stack.pop()
                    outs.pop()
                while len(stack) >= 2 and q <= stack[-2]:
                    del stack[-2:]
                    del outs[-2:]
                if stack:
                    outs.append(outs[-1] - 2.0 * ev[stack[-1]][q])
                    stack.append(q)
                else:
                    stack = [0]
                    outs = [-total]
        result.append(outs[-1])
    return result
