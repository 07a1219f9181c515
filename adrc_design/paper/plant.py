"""The paper's actuator: the quasilinear piezo stage and its Preisach hysteresis.

Paper values (Section IV.A): ``b = 1.78e10`` and the primary resonance ``sqrt(k/m) = 4e5/3`` rad/s
(21.2 kHz). Because ``(4e5/3)^2 = 1.78e10 = b`` the static gain from ``u`` to ``v`` is one: a unit
control signal holds ``v = 1`` (before hysteresis). No viscous damping: in the quasilinear model
dissipation comes from the rate-independent hysteresis only (the paper's argument against the
semilinear eq. 1).

Choices where the paper is silent (its coefficients are in a thesis we do not have), and why:

* elastic harmonic: anti-resonance ``wz = 4e5`` rad/s (3 wn, 63.7 kHz) and resonance
  ``wp = 4.4e5`` rad/s (3.3 wn, 70 kHz), both with damping ratio 0.01 (Q = 50, "high Q factor
  devices"). Its high-frequency gain ``(wp/wz)^2 = 1.21`` is a 21 % mismatch between the true and
  the data-sheet ``b`` above 70 kHz, which the LADRC must tolerate (its discrete closed loop with
  the paper tuning stays stable for ``b/b0`` up to at least 3 with this harmonic).
* amplifier saturation ``u_max = 1`` control unit (paper value).
* the hysteresis: :func:`paper_hysteresis`, the Gaussian Preisach density of
  :meth:`sim.hysteresis.PreisachModel.gaussian` on a 100-threshold grid over ``v`` in [-1, 1]
  with ``r_width = 0.3`` (wider relays than the library's 15 % default, because here the
  identity in ``I + P`` dilutes the loop) and total weight ``W = 0.65``. Traced by the position
  ``x = +-0.7`` (the paper's amplitude) from the demagnetized state, the ``x``-versus-``v`` loop
  of ``I + P`` then has a maximal vertical width of 17 % of its span (paper: "at times 20 % or
  more"), with ``|P| <= 0.26`` and ``|v| <= 0.44``. Initial state: demagnetized (AC
  demagnetization about 0). On the discrete grid the demagnetized output is not exactly zero
  (``P = -0.0065`` for the default), so at ``x = 0`` the solve gives ``v = 0.0065`` and the run
  starts with a small force, in effect a 0.0065-unit input step at ``t = 0``; its effect on the
  nominal figure is ~2e-5 % (measured), so we keep ``x(0) = 0``.
"""

from __future__ import annotations

from typing import Any

from sim.actuator import PiezoParameters
from sim.hysteresis import PreisachModel

from . import constants as C

__all__ = ["paper_actuator", "paper_hysteresis"]


def paper_actuator(**changes: Any) -> PiezoParameters:
    """The paper's piezo actuator, optionally with some parameters changed.

    Parameters
    ----------
    **changes
        :class:`sim.actuator.PiezoParameters` fields to override.

    Returns
    -------
    sim.actuator.PiezoParameters
    """
    params = dict(b=C.B, wn=C.WN, harmonic_zero=C.HARMONIC_ZERO,
                  harmonic_zero_damping=C.HARMONIC_ZERO_DAMPING, harmonic_pole=C.HARMONIC_POLE,
                  harmonic_pole_damping=C.HARMONIC_POLE_DAMPING, u_max=C.U_MAX,
                  elastic_harmonic=True)
    unknown = set(changes) - set(params)
    if unknown:
        raise TypeError(f"unknown PiezoParameters field(s): {sorted(unknown)}")
    params.update(changes)
    return PiezoParameters(**params)


def paper_hysteresis(**changes: Any) -> PreisachModel:
    """The paper actuator's hysteresis: a :class:`sim.hysteresis.PreisachModel`.

    Parameters
    ----------
    **changes
        Parameters of :meth:`sim.hysteresis.PreisachModel.gaussian` to override
        (see :data:`adrc_design.paper.constants.HYSTERESIS`).

    Returns
    -------
    sim.hysteresis.PreisachModel
        The simulation starts it demagnetized.
    """
    unknown = set(changes) - set(C.HYSTERESIS)
    if unknown:
        raise TypeError(f"unknown paper_hysteresis parameter(s): {sorted(unknown)}")
    return PreisachModel.gaussian(**{**C.HYSTERESIS, **changes})
