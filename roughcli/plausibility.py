"""Material values that are valid but probably a unit slip: the warnings' single source.

Young's modulus is given in Pa and hardness in MPa; a value typed in GPa (``--hardness
2.5`` for 2.5 GPa) is accepted by the range checks yet gives a physically absurd run
(2.5 MPa is softer than lead, so every contact point yields: 100 % plastic contact).
:func:`material_warnings` takes plain values and returns one message per suspect value;
the caller (``roughcli.config.plausibility_warnings``, which the CLI prints) decides
what to do with them.

Bounds, from materials a rough-contact run meets (Ashby, *Materials Selection in
Mechanical Design*, 4th ed., charts of modulus and hardness): moduli of solids lie between
about 1 MPa (soft elastomers) and 1.2 TPa (diamond); hardness between some 50 MPa (soft
polymers, lead, indium ~ 10 HV) and about 100 GPa (diamond).
"""

from __future__ import annotations

import math

__all__ = ["material_warnings", "MODULUS_RANGE_PA", "HARDNESS_RANGE_MPA"]

#: Plausible Young's moduli of solids [Pa]: a soft elastomer to beyond diamond.
MODULUS_RANGE_PA = (1e6, 2e12)
#: Plausible (indentation) hardness [MPa]: soft metals and polymers to diamond.
HARDNESS_RANGE_MPA = (50.0, 1e5)


def material_warnings(modulus1: float, modulus2: float | None = None,
                      hardness: float | None = None) -> list[str]:
    """Messages for moduli [Pa] and a hardness [MPa] outside the plausible ranges.

    Parameters
    ----------
    modulus1, modulus2 : float [Pa]
        Young's moduli of the rough body (``--modulus1``) and the counter-body
        (``--modulus2``; None to skip).
    hardness : float [MPa] or None
        Hardness of the rough body (``--hardness``); None: elastic, nothing to check.

    Returns
    -------
    list of str
        One line per suspect value, naming the flag, the value, the range and the
        likely slip; empty when every value is plausible (or not finite: the range
        checks refuse those).
    """
    out = []
    lo, hi = MODULUS_RANGE_PA
    for flag, e in (("--modulus1", modulus1), ("--modulus2", modulus2)):
        if e is None or not math.isfinite(e):
            continue
        if e < lo:
            out.append(f"{flag} {e:g} Pa is implausibly small for a solid (expected {lo:g} to "
                       f"{hi:g} Pa): moduli are in Pa (210e9 for steel), not GPa or MPa")
        elif e > hi:
            out.append(f"{flag} {e:g} Pa is implausibly large (expected {lo:g} to {hi:g} Pa; "
                       f"diamond is 1.05e12): moduli are in Pa (210e9 for steel)")
    lo, hi = HARDNESS_RANGE_MPA
    if hardness is not None and math.isfinite(hardness):
        if hardness < lo:
            out.append(f"--hardness {hardness:g} MPa is implausibly small (expected {lo:g} to "
                       f"{hi:g} MPa; below it nearly every contact yields): hardness is in "
                       f"MPa (2500 for grey cast iron), not GPa")
        elif hardness > hi:
            out.append(f"--hardness {hardness:g} MPa is implausibly large (expected {lo:g} to "
                       f"{hi:g} MPa; diamond is about 1e5): hardness is in MPa (2500 for grey "
                       f"cast iron), not kPa or Pa")
    return out
