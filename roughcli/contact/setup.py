"""The physics set-up of a run: E', the reduced radius, the auto g0 and the reference length.

The rules that turn the run description (:mod:`roughcli.description`) and the measured
surface into the numbers the solver takes, in one place:

- E' = 2 / [(1 - nu1^2)/E1 + (1 - nu2^2)/E2] (SPEC Sec. 1), or the ``--contact-modulus``
  given directly; a rigid body (modulus inf) adds no compliance.
- R = 1 / (1/R1 + 1/R2).
- g0 = auto: 0.2 x Sq (paper Sec. 3.2), of the filtered sections when a filter is on.
- The reference length l: given, else the section length under load control with
  L >= 4 mm (any l > L/4 keeps K positive definite, SPEC Sec. 4), else 1 mm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from roughcli.contact.gap import reduced_radius
from roughcli.contact.kernel import contact_modulus
from roughcli.errors import ParameterError

__all__ = ["ContactSetup", "effective_modulus", "auto_g0", "reference_length", "section_setup"]


@dataclass(frozen=True)
class ContactSetup:
    """What the solver of a section takes from the description and the surface."""

    contact_modulus: float  # MPa
    radius: float  # mm
    g0: float | None  # mm (None: load control)
    g0_rule: str
    load: float | None  # N/mm
    reference_length: float  # mm
    reference_length_source: str


def effective_modulus(desc) -> float:
    """E' [MPa] of the run: ``bodies.contact_modulus`` or from the two bodies' moduli."""
    if desc.bodies.contact_modulus is not None:
        return float(desc.bodies.contact_modulus)
    return contact_modulus(desc.body1.modulus, desc.body1.poisson,
                           desc.body2.modulus, desc.body2.poisson)


def auto_g0(sq: float, filtered: bool) -> tuple[float, str]:
    """g0 = 0.2 Sq [mm] and the rule's wording (paper Sec. 3.2)."""
    if not (math.isfinite(sq) and sq > 0):
        raise ParameterError("g0 = auto needs a rough surface (Sq > 0): give --g0 or --load")
    return 0.2 * sq, ("auto: 0.2 x Sq of the filtered sections" if filtered else
                      "auto: 0.2 x Sq of the form-removed map (paper Sec. 3.2)")


def reference_length(given: float | None, load_control: bool, length: float) -> tuple[float, str]:
    """The reference length l [mm] of the logarithm and where it came from (SPEC Sec. 4)."""
    if given is not None:
        return float(given), "given"
    if load_control and length >= 4.0:
        return float(length), "auto: section length (load control; pressure does not depend on l)"
    return 1.0, "default (paper's convention, 1 mm)"


def section_setup(desc, *, nx: int, dx: float, sq: float) -> ContactSetup:
    """The set-up of sections of ``nx`` points ``dx`` [mm] apart, surface ``sq`` [mm]."""
    loading = desc.loading
    load = loading.load
    length = nx * dx
    if loading.mean_pressure is not None:  # a section of length L carries pbar L
        load = float(loading.mean_pressure) * nx * dx
    g0, g0_rule = loading.g0, "given"
    if load is None and g0 == "auto":
        g0, g0_rule = auto_g0(sq, desc.input.filtered)
    ref, ref_source = reference_length(loading.reference_length, load is not None, length)
    return ContactSetup(effective_modulus(desc), reduced_radius(desc.body1.radius, desc.body2.radius),
                        None if g0 is None else float(g0), g0_rule, load, ref, ref_source)
