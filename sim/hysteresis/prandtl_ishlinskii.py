"""The play operator and the Prandtl-Ishlinskii operator with its closed-form inverse.

The play (backlash) operator of radius ``r`` is ``p_r[u](t) = max(u(t) - r, min(u(t) + r,
p_r(t - 1)))``; a Prandtl-Ishlinskii operator is a weighted sum of plays plus a linear part
(Krejci 1996; Brokate & Sprekels 1996). Every Preisach relay is a play seen through a sign:
``R_{alpha, beta}[u] = sign(p_r[u] - s)`` with ``r = (alpha - beta)/2``, ``s = (alpha + beta)/2``
(the tests check it). The loops run in the compiled kernels, imported on first use.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._common import check_finite, kernels, readonly, real_array, signal

__all__ = ["play", "PrandtlIshlinskii"]


def play(u, radius, initial=0.0):
    """Play (backlash) operator ``p_r[u](t) = max(u(t) - r, min(u(t) + r, p_r(t - 1)))``.

    Krejci 1996; Brokate & Sprekels 1996.

    Parameters
    ----------
    u : array_like, shape (T,) or (B, T)
        Finite input record, one trajectory or a batch.
    radius : float
        ``r >= 0``.
    initial : float or array_like, shape (B,)
        ``p_r(-1)``, the state before the first sample.

    Returns
    -------
    numpy.ndarray
        Same shape as ``u``.

    Raises
    ------
    TypeError
        ``u`` or ``initial`` is not real.
    ValueError
        ``u`` is not 1-D or 2-D or not finite, ``radius`` is not finite and >= 0, or ``initial``
        is not finite.
    """
    a = signal(u)
    if not (np.isfinite(radius) and radius >= 0):
        raise ValueError(f"radius must be finite and >= 0, got {radius!r}")
    a2 = np.ascontiguousarray(a if a.ndim == 2 else a[None, :])
    p0 = real_array(initial, "initial")
    check_finite(p0, "initial")
    p = np.ascontiguousarray(np.broadcast_to(p0, (a2.shape[0],)).reshape(-1, 1).copy())
    out = np.empty((a2.shape[0], 1, a2.shape[1]))
    kernels().play_batch(p, np.array([float(radius)]), a2, out)
    return out[0, 0] if a.ndim == 1 else out[:, 0, :]


@dataclass(frozen=True, eq=False)
class PrandtlIshlinskii:
    """Prandtl-Ishlinskii operator ``y = a0 u + sum_i weights[i] p_{radii[i]}[u]``.

    Parameters
    ----------
    radii : array_like, shape (R,)
        Strictly increasing play radii ``r_i >= 0``.
    weights : array_like, shape (R,)
        Play weights; the loading curve ``phi(r) = a0 r + sum_i w_i (r - r_i)^+`` must be strictly
        increasing (all slopes ``a0 + sum_{i <= j} w_i > 0``), which makes the operator
        invertible. Non-negative weights are the usual (monotone) case.
    a0 : float
        Weight of the linear (radius-0) part, > 0.

    Raises
    ------
    TypeError
        ``radii`` or ``weights`` is not an array of real numbers.
    ValueError
        ``radii`` is not 1-D, finite, >= 0 and strictly increasing; ``weights`` does not have
        its shape or is not finite; ``a0`` is not finite and > 0; or the loading curve is not
        strictly increasing.

    Notes
    -----
    The inverse is again a Prandtl-Ishlinskii operator (Krejci 1996; Brokate & Sprekels 1996,
    the composition rule of plays): radii ``r'_j = phi(r_j)``, ``a0' = 1 / a0``, weights
    ``w'_j = 1 / A_j - 1 / A_(j-1)`` with slopes ``A_j = a0 + sum_{i <= j} w_i`` (``A_(-1) = a0``),
    and play states ``p'_j = A_j p_j + sum_{i > j} w_i p_i`` (:meth:`inverse_state`).
    """

    radii: np.ndarray
    weights: np.ndarray
    a0: float = 1.0

    def __post_init__(self):
        r = real_array(self.radii, "radii")
        w = real_array(self.weights, "weights")
        if r.ndim != 1 or r.shape[0] < 1:
            raise ValueError(f"radii must be a 1-D array of at least 1 value, got shape {r.shape}")
        if w.shape != r.shape:
            raise ValueError(f"weights must have the shape of radii {r.shape}, got {w.shape}")
        check_finite(r, "radii")
        check_finite(w, "weights")
        if (r < 0).any():
            raise ValueError("radii must be >= 0")
        if (np.diff(r) <= 0).any():
            raise ValueError("radii must be strictly increasing")
        if not (np.isfinite(self.a0) and self.a0 > 0):
            raise ValueError(f"a0 must be finite and > 0, got {self.a0!r}")
        slopes = self.a0 + np.cumsum(w)
        if (slopes <= 0).any():
            j = int(np.flatnonzero(slopes <= 0)[0])
            raise ValueError(f"the loading curve must be strictly increasing: slope "
                             f"a0 + sum(weights[:{j + 1}]) = {slopes[j]!r} <= 0")
        object.__setattr__(self, "radii", readonly(r))
        object.__setattr__(self, "weights", readonly(w))
        object.__setattr__(self, "a0", float(self.a0))

    def new_state(self, batch=None, history=None):
        """Play states: zero (virgin) or after ``history`` from zero.

        Parameters
        ----------
        batch : int or None
            Number of trajectories (None: one trajectory).
        history : array_like, shape (T,) or (batch, T), optional
            Input applied from the virgin state (a 1-D history is used for every trajectory).

        Returns
        -------
        numpy.ndarray
            float64, shape ``(R,)`` (``batch`` None) or ``(B, R)``.

        Raises
        ------
        TypeError
            ``history`` is not real.
        ValueError
            ``history`` is not 1-D or 2-D, not finite, or has another number of trajectories
            than ``batch``.
        """
        nb = 1 if batch is None else int(batch)
        p = np.zeros((nb, self.radii.shape[0]))
        if history is not None:
            h = signal(history, "history")
            h2 = np.broadcast_to(h, (nb, h.shape[-1])) if h.ndim == 1 else h
            if h2.shape[0] != nb:
                raise ValueError(f"history has {h2.shape[0]} trajectories, batch is {nb}")
            self._run(np.ascontiguousarray(h2), p)
        return p[0] if batch is None else p

    def _run(self, a2, p):
        y = np.empty_like(a2)
        kernels().prandtl_ishlinskii_batch(p, self.radii, self.weights, self.a0, a2, y)
        return y

    def apply(self, u, state=None):
        """Output for a whole input record.

        Parameters
        ----------
        u : array_like, shape (T,) or (B, T)
            Finite input record.
        state : numpy.ndarray, optional
            Play states from :meth:`new_state` (shape ``(R,)`` or ``(B, R)``), advanced in
            place; default the virgin state.

        Returns
        -------
        numpy.ndarray
            Same shape as ``u``.

        Raises
        ------
        TypeError
            ``u`` is not real.
        ValueError
            ``u`` is not 1-D or 2-D or not finite, or ``state`` is not a writeable C-contiguous
            float64 array of the matching shape.
        """
        a = signal(u)
        if state is None:
            state = self.new_state(None if a.ndim == 1 else a.shape[0])
        st = np.asarray(state)
        want = (self.radii.shape[0],) if a.ndim == 1 else (a.shape[0], self.radii.shape[0])
        if st.shape != want or st.dtype != np.float64:
            raise ValueError(f"state must be a float64 array of shape {want}, got "
                             f"{st.shape} {st.dtype}")
        p = st.reshape(-1, self.radii.shape[0])
        if not p.flags.c_contiguous or not p.flags.writeable:
            raise ValueError("state must be a writeable C-contiguous array")
        y = self._run(np.ascontiguousarray(a if a.ndim == 2 else a[None, :]), p)
        return y[0] if a.ndim == 1 else y

    def loading_curve(self, r):
        """Virgin curve from zero: ``phi(r) = a0 r + sum_i w_i (r - r_i)^+``.

        Parameters
        ----------
        r : array_like
            Input amplitudes.

        Returns
        -------
        numpy.ndarray
            ``phi(r)``, the shape of ``r``.
        """
        r = np.asarray(r, dtype=np.float64)
        return self.a0 * r + np.sum(self.weights * np.maximum(r[..., None] - self.radii, 0.0),
                                    axis=-1)

    def inverse(self):
        """The inverse operator in closed form (class Notes).

        Returns
        -------
        PrandtlIshlinskii
            The operator with ``inverse().apply(self.apply(u)) == u`` from the virgin state.
        """
        slopes = self.a0 + np.cumsum(self.weights)
        prev = np.concatenate([[self.a0], slopes[:-1]])
        radii = self.loading_curve(self.radii)
        return PrandtlIshlinskii(radii, 1.0 / slopes - 1.0 / prev, 1.0 / self.a0)

    def inverse_state(self, state):
        """Play states of :meth:`inverse` matching forward states.

        ``p'_j = A_j p_j + sum_{i > j} w_i p_i`` with slopes ``A_j = a0 + sum_{i <= j} w_i``.

        Parameters
        ----------
        state : array_like, shape (R,) or (B, R)
            Play states of this operator.

        Returns
        -------
        numpy.ndarray
            States of :meth:`inverse`, same shape (C-contiguous).
        """
        p = np.asarray(state, dtype=np.float64)
        w = self.weights
        slopes = self.a0 + np.cumsum(w)
        wp = w * p
        tail = np.cumsum(wp[..., ::-1], axis=-1)[..., ::-1] - wp  # sum_{i > j} w_i p_i
        return np.ascontiguousarray(slopes * p + tail)
