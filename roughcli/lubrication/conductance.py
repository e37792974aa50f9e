"""Thermal contact conductance from the exact normal stiffness (SPEC Sec. 13).

Barber's analogy between the elastic and the conduction problem of a contact between two
half-spaces: with the exact incremental stiffness K = dF/d(delta) (the frozen-set value of
SPEC Sec. 12) the thermal (or electrical) conductance of the same contact is

    C = k_h K / E*,   k_h = 2 k1 k2 / (k1 + k2),   E* = E'/2.

One circular contact of radius a has K = 2 E* a, so C = 2 k_h a (Holm's constriction).

Units. Areal: K [N/mm], E* [MPa] -> K / E* [mm]; C = k_h [W/(m K)] x K / E* x 1e-3 [m/mm]
gives W/K. Sections (plane strain): K is per unit length [N/mm/mm], K / E* is dimensionless
and C is a conductance per unit length of contact [W/(m K)] (W per kelvin per metre along
y). The plane-strain stiffness depends on the reference length l of the logarithmic kernel
(SPEC Sec. 4), so the per-length conductance of a section does too; the areal one does not.

References
----------
Barber, J. R. (2003) Bounds on the electrical resistance between contacting elastic rough
bodies. Proc. R. Soc. Lond. A 459, 53-66, doi:10.1098/rspa.2002.1038.
"""

from __future__ import annotations

import math

import numpy as np

from roughcli.errors import ParameterError

__all__ = ["harmonic_conductivity", "conductance", "check_conductivities", "MM_TO_M"]

MM_TO_M = 1e-3


def check_conductivities(k1, k2) -> tuple[float, float] | None:
    """Both conductivities [W/(m K)] or neither; positive and finite. None when neither.

    Raises
    ------
    ParameterError
        One given without the other, or not a positive number.
    """
    if k1 is None and k2 is None:
        return None
    if k1 is None or k2 is None:
        missing = "--conductivity1 (body1.conductivity)" if k1 is None else \
            "--conductivity2 (body2.conductivity)"
        raise ParameterError(f"the conductance needs both bodies' conductivities: give "
                             f"{missing} too (W/(m K), e.g. 50 for steel)")
    for name, k in (("--conductivity1", k1), ("--conductivity2", k2)):
        if not (math.isfinite(k) and k > 0):
            raise ParameterError(f"{name} = {k!r} W/(m K) must be a positive thermal "
                                 f"conductivity, e.g. 50 for steel")
    return float(k1), float(k2)


def harmonic_conductivity(k1: float, k2: float) -> float:
    """k_h = 2 k1 k2 / (k1 + k2) [W/(m K)]."""
    return 2.0 * k1 * k2 / (k1 + k2)


def conductance(stiffness, contact_modulus: float, k1: float, k2: float, *,
                areal: bool):
    """C = k_h K / E* per step.

    Parameters
    ----------
    stiffness : float or ndarray
        K [N/mm] (areal) or K per unit length [N/mm/mm] (sections).
    contact_modulus : float [MPa]
        E' (E* = E'/2).
    k1, k2 : float [W/(m K)]
    areal : bool
        True: C in W/K; False: C per unit length in W/(m K).
    """
    k = np.asarray(stiffness, dtype=float)
    c = harmonic_conductivity(k1, k2) * k / (0.5 * contact_modulus)
    if areal:
        c = c * MM_TO_M
    return float(c) if c.ndim == 0 else c
