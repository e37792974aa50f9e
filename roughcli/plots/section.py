"""The paper's section figure (Figs. 4, 6, 8): gaps and pressure along one section.

Library functions that return :class:`matplotlib.figure.Figure` objects; nothing here
prints or touches pyplot's global state (figures are made with ``Figure`` directly and
drawn by the Agg canvas, so no display is needed).

Normalisation of the section figure (:func:`section_normalisation`):

- ``"hertz"``, the paper's Sec. 3.1 (Fig. 4, a smooth body with a small waviness):
  x / b with b = sqrt(8 F R / (pi E')) the Hertz half-width of the section's force F, the
  reduced radius R and the contact modulus E'; gaps as g R / b^2 and e R / b^2; p / p_max.
- ``"measured"``, the paper's Sec. 3.2 (Figs. 6 and 8, measured maps): x in mm; gaps
  divided by the section's largest initial gap, g / g_max and e / g_max; p / p_max.

The rule: ``"hertz"`` when the reduced radius is finite, the section carries a positive
force, the Hertz half-width fits inside the section (b <= L / 2) and the curvature over
the Hertz zone dominates the roughness, b^2 / (2 R) >= max |z - z_ref| (the body's own
shape then decides where the contact is, as in Sec. 3.1). Otherwise ``"measured"``:
flat bodies, a failed section, or roughness that is larger than the Hertz indentation
(the paper's liner and polished cases: b^2 / (2 R) is about 2e-4 mm and 5e-6 mm against
peaks of 6e-4 mm and 2e-5 mm). The rule is applied to the section being drawn.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from roughcli.contact.stress import contact_runs
from roughcli.errors import ParameterError, SectionError
from roughcli.plots.common import (
    FINAL_STYLE,
    INITIAL_STYLE,
    LABELS,
    PATCH_STYLE,
    PRESSURE_STYLE,
    attr_float,
    display_length,
    new_figure,
    require_fields,
    result_name,
)

__all__ = ["select_section", "section_normalisation", "section_figure"]


def select_section(ds, y: float) -> int:
    """Index of the solved section at ``y`` [mm], by the solve's own row rule.

    ``y`` takes the nearest row, k = floor(y / dy + 1/2) (SPEC Sec. 5a), which must be one
    of the solved rows.
    """
    ys = np.asarray(ds["y"].values, dtype=float)
    rows = np.asarray(ds["row"].values, dtype=int)
    listing = ", ".join(f"{v:.6g}" for v in ys[:20]) + (" ..." if ys.size > 20 else "")
    if not math.isfinite(y):
        raise SectionError(f"--section {y!r} is not a finite position in mm")
    dy = attr_float(ds, "pixel_size_y_mm")
    if math.isfinite(dy) and dy > 0:
        k = int(math.floor(y / dy + 0.5))
        hit = np.nonzero(rows == k)[0]
    else:  # a single profile: its only section is y = 0
        hit = np.nonzero(np.abs(ys - y) <= 1e-9)[0]
    if hit.size == 0:
        raise SectionError(
            f"no solved section at y = {y:g} mm in {result_name(ds)}: solved are y = {listing} mm"
        )
    return int(hit[0])


# --- the section figure -------------------------------------------------------------------

def _hertz_half_width(force, radius, e_prime) -> float:
    """b = sqrt(8 F R / (pi E')) [mm] (SPEC Sec. 7)."""
    if not (force > 0 and math.isfinite(radius) and e_prime > 0):
        return math.nan
    return math.sqrt(8.0 * force * radius / (math.pi * e_prime))


def section_normalisation(ds, i: int) -> tuple[str, str]:
    """``("hertz" | "measured", reason)`` for section ``i`` (the rule in the module doc)."""
    radius = attr_float(ds, "reduced_radius_mm")
    e_prime = attr_float(ds, "contact_modulus_MPa")
    force = float(ds["force"].values[i])
    if not math.isfinite(radius):
        return "measured", "flat bodies (R = inf): Sec. 3.2 normalisation"
    b = _hertz_half_width(force, radius, e_prime)
    if not math.isfinite(b):
        return "measured", "no positive force on the section: Sec. 3.2 normalisation"
    x = np.asarray(ds["x"].values, dtype=float)
    half_length = (x.max() - x.min()) / 2.0
    if b > half_length:
        return "measured", (f"Hertz half-width b = {b:.3g} mm exceeds the half-section "
                            f"{half_length:.3g} mm: Sec. 3.2 normalisation")
    rough = float(np.nanmax(np.abs(ds["height"].values[i])))
    indent = b * b / (2.0 * radius)
    if indent < rough:
        return "measured", (f"roughness {rough:.2g} mm > Hertz indentation b²/2R = "
                            f"{indent:.2g} mm: Sec. 3.2 normalisation")
    return "hertz", (f"smooth body plus waviness (b²/2R = {indent:.2g} mm >= roughness "
                     f"{rough:.2g} mm): Sec. 3.1 normalisation, b = {b:.4g} mm")


def _initial_gap_from_attrs(ds, i, x):
    """g = g0 + x^2/(2R) - (z - z_ref) [mm] for a section the solver did not answer.

    Only in displacement control (g0 is in the attrs); NaN under load control, where g0 is
    the unknown the failed solve should have found."""
    g0 = attr_float(ds, "g0_mm")
    radius = attr_float(ds, "reduced_radius_mm")
    height = np.asarray(ds["height"].values[i], dtype=float)
    curvature = x * x / (2.0 * radius) if math.isfinite(radius) else 0.0
    return g0 + curvature - height


def _shade_contact(ax, x, pressure, h):
    runs = contact_runs(pressure)
    for n, (a, b) in enumerate(runs):
        ax.axvspan(x[a] - h / 2, x[b] + h / 2, label="contact (p > 0)" if n == 0 else None,
                   **PATCH_STYLE)
    return len(runs)


def section_figure(ds, y: float, absolute: bool = False, normalisation: str | None = None):
    """The paper's Fig. 4/6/8 for the section at ``y``: gaps and pressure along x.

    Parameters
    ----------
    ds : xarray.Dataset
        A result with per-section fields (``solve --fields``).
    y : float [mm]
        Section position (the nearest row, which must have been solved).
    absolute : bool
        Physical units: gaps on the left axis (µm when under 1 mm, else mm), pressure [MPa]
        on a twin right axis.
    normalisation : {"hertz", "measured"} or None
        Force a normalisation; None applies :func:`section_normalisation`.

    Returns
    -------
    matplotlib.figure.Figure
        ``fig.axes[0]`` is the gap (or normalised) axis; with ``absolute`` ``fig.axes[1]``
        is the pressure axis. Shaded spans mark the contact patches (p > 0).

    References
    ----------
    Quintana Castillo, Luersen, Profito, Determination of contact pressure distribution on
    frictionless rough surfaces using an optimisation approach, Secs. 3.1 and 3.2.
    """
    require_fields(ds)
    i = select_section(ds, y)
    x = np.asarray(ds["x"].values, dtype=float)
    h = float(x[1] - x[0]) if x.size > 1 else 1.0
    p = np.asarray(ds["pressure"].values[i], dtype=float)
    g = np.asarray(ds["initial_gap"].values[i], dtype=float)
    e = np.asarray(ds["final_gap"].values[i], dtype=float)
    force = float(ds["force"].values[i])
    pmax = float(ds["max_pressure"].values[i])
    status = str(ds["status_message"].values[i]) if "status_message" in ds else ""
    solved = bool(np.isfinite(p).all() and np.isfinite(force))
    if not np.isfinite(g).any():
        g = _initial_gap_from_attrs(ds, i, x)
    row = int(ds["row"].values[i])
    y_i = float(ds["y"].values[i])

    if normalisation is None:
        mode, reason = section_normalisation(ds, i)
    elif normalisation in ("hertz", "measured"):
        mode, reason = normalisation, f"{normalisation} normalisation (chosen)"
        if mode == "hertz" and not math.isfinite(_hertz_half_width(
                force, attr_float(ds, "reduced_radius_mm"), attr_float(ds, "contact_modulus_MPa"))):
            raise ParameterError("hertz normalisation needs a finite reduced radius and a "
                                 "positive force on the section: use 'measured'")
    else:
        raise ParameterError(f"`normalisation` must be 'hertz', 'measured' or None, "
                             f"got {normalisation!r}")

    fig = new_figure(9.0, 4.8)
    ax = fig.add_subplot()
    title = (f"{Path(str(ds.attrs.get('input_file', ''))).name}, section y = {y_i:.4f} mm "
             f"(row {row})")
    if solved:
        title += f": F = {force:.4g} N/mm, p_max = {pmax:.4g} MPa"
    else:
        title += f": not solved ({status})"

    if absolute:
        gap_f, gap_u = display_length(np.concatenate([g, e]))  # µm below 1 mm (display only)
        ax.plot(x, g * gap_f, label="initial gap g", **INITIAL_STYLE)
        ax.plot(x, e * gap_f, label="final gap e", **FINAL_STYLE)
        ax.axhline(0.0, color="0.6", linewidth=0.6)
        _shade_contact(ax, x, p, h)
        ax.set_xlabel(LABELS["x_mm"])
        ax.set_ylabel(LABELS["gap"].format(unit=gap_u))
        ax2 = ax.twinx()
        ax2.plot(x, p, label="pressure p", **PRESSURE_STYLE)
        ax2.set_ylabel(LABELS["pressure_MPa"], color=PRESSURE_STYLE["color"])
        ax2.tick_params(axis="y", colors=PRESSURE_STYLE["color"])
        if solved and pmax > 0:
            ax2.set_ylim(0.0, 1.05 * pmax)
        handles = ax.get_legend_handles_labels()
        handles2 = ax2.get_legend_handles_labels()
        if solved and pmax > 0:  # pressure 0 on the gap axis's 0
            lo, hi = ax.get_ylim()
            if lo < 0 < hi:
                f0 = -lo / (hi - lo)
                top = 1.05 * pmax
                ax2.set_ylim(-f0 / (1.0 - f0) * top, top)
                from matplotlib.ticker import MaxNLocator

                ticks = MaxNLocator(nbins=6).tick_values(0.0, top)
                ax2.set_yticks([t for t in ticks if 0.0 <= t <= top])  # no negative pressure
        pairs = list(zip(handles[0] + handles2[0], handles[1] + handles2[1]))
        pairs.sort(key=lambda hl: hl[1].startswith("contact"))  # contact patches last
        fig.legend([h for h, _ in pairs], [lb for _, lb in pairs], loc="outside lower center",
                   fontsize="small", ncols=4)
        ax.set_title(title, fontsize="medium")
        return fig

    if mode == "hertz":
        radius = attr_float(ds, "reduced_radius_mm")
        b = _hertz_half_width(force, radius, attr_float(ds, "contact_modulus_MPa"))
        xs, gs, es = x / b, g * radius / b**2, e * radius / b**2
        labels = ("initial gap g R/b²", "final gap e R/b²")
        ax.set_xlabel(LABELS["x_hertz"])
        ax.set_ylabel(LABELS["norm_hertz"])
        hs = h / b
    else:
        gmax = float(np.nanmax(g)) if np.isfinite(g).any() else 1.0
        scale = gmax if gmax > 0 else 1.0
        xs, gs, es = x, g / scale, e / scale
        labels = ("initial gap g/g_max", "final gap e/g_max")
        ax.set_xlabel(LABELS["x_mm"])
        ax.set_ylabel(LABELS["norm_measured"])
        hs = h
    ps = p / pmax if solved and pmax > 0 else np.zeros_like(p) * np.nan
    ax.plot(xs, gs, label=labels[0], **INITIAL_STYLE)
    ax.plot(xs, es, label=labels[1], **FINAL_STYLE)
    ax.plot(xs, ps, label="pressure p/p_max", **PRESSURE_STYLE)
    ax.axhline(0.0, color="0.6", linewidth=0.6)
    _shade_contact(ax, xs, p, hs)
    if mode == "measured" and np.isfinite(gs).any():
        top = max(1.1, float(np.nanmax(np.concatenate([gs, np.nan_to_num(es, nan=0.0)]))) + 0.05)
        ax.set_ylim(min(-0.05, float(np.nanmin(gs)) - 0.05), top)
    if not solved:
        ax.text(0.5, 0.5, f"not solved: {status}", transform=ax.transAxes, ha="center",
                va="center", color="tab:red")
    fig.legend(loc="outside lower center", fontsize="small", ncols=4)
    ax.set_title(f"{title}\n{reason}", fontsize="medium")
    return fig


