"""The paper's LADRC tuning as a design object."""

from __future__ import annotations

from adrc_design.design import LADRCDesign

from . import constants as C

__all__ = ["paper_design"]


def paper_design(h: float | None = None) -> LADRCDesign:
    """The paper's tuning: n = 2, b0 = 1.78e10, wo = 4e7/3 rad/s, wc = wo/3 (section IV.A).

    Parameters
    ----------
    h : float, optional
        Sample time in s (the paper scenario uses :data:`constants.H`, 10 ns); continuous when
        omitted.

    Returns
    -------
    LADRCDesign

    Examples
    --------
    >>> from adrc_design.paper import paper_design
    >>> d = paper_design(h=1e-8)
    >>> d.order, d.b0, round(d.wo / d.wc, 12)
    (2, 17800000000.0, 3.0)
    """
    return LADRCDesign(order=C.ORDER, b0=C.B, wo=C.WO, wc=C.WC, h=h, p_on=C.P_ON)
