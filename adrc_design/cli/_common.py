"""What several verbs share: a design built from options, its errors naming those options."""

from __future__ import annotations

import math
import numbers

__all__ = ["OPTION_NAMES", "design_from_options"]

#: design field -> the option that sets it
OPTION_NAMES = {"order": "--order", "b0": "--b0", "wo": "--wo", "wc": "--wc", "h": "--h"}


def design_from_options(*, names=None, **fields):
    """An :class:`~adrc_design.LADRCDesign` whose range errors name the command-line options.

    Parameters
    ----------
    names : dict, optional
        Field -> option name (default :data:`OPTION_NAMES`).
    **fields
        The design's fields (``order, b0, wo, wc, h, p_on``, ...).

    Returns
    -------
    LADRCDesign

    Raises
    ------
    InvalidParameterError
        A value out of its documented range (the message names the option) or invalid.
    """
    from adrc_design.design import WC_RULE_RATIO, LADRCDesign
    from adrc_design.errors import InvalidParameterError
    from adrc_design.limits import check_design_numbers

    try:
        return LADRCDesign(**fields)
    except InvalidParameterError:
        order, b0, wo, wc, h = (fields.get(k) for k in ("order", "b0", "wo", "wc", "h"))
        order = 2 if order is None else order
        wc = wo / WC_RULE_RATIO if wc is None and _finite(wo) else wc
        if (isinstance(order, int) and order >= 1 and all(_finite(v) for v in (b0, wo, wc))
                and b0 != 0 and wo > 0 and wc > 0 and (h is None or (_finite(h) and h > 0))):
            # a range error of adrc_design.limits: say it with the options the user wrote
            check_design_numbers(order, b0, wo, wc, h, names=OPTION_NAMES if names is None
                                 else names)
        raise


def _finite(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v)
