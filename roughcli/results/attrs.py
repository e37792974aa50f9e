"""The global attributes of every result file: how it was made and every parameter.

One module owns them (issue 19): the section runs of ``solve`` and ``batch``
(:func:`run_attrs`), the sweeps (:func:`sweep_attrs`) and the areal mode
(:func:`areal_attrs`) assemble the same blocks (provenance, input, form and filter,
bodies, loading, solver, stress), each block written once. Numbers are stored as numbers
(an infinite radius as the float ``inf``); a quantity that does not apply is a short text
saying why ("none (elastic)", "n/a (displacement control)"). One name per quantity: the
hardness is ``hardness1_MPa`` in every file (the areal mode's former ``hardness_MPa``
duplicate is gone).

The functions read a prepared run (``roughcli.runs.pipeline.PreparedRun`` or the areal
one) and its run description; they import nothing from ``runs``.
"""

from __future__ import annotations

import math
import sys
from datetime import UTC, datetime

import numpy as np

from roughcli._version import __version__
from roughcli.description import PARAMS
from roughcli.io.hashing import file_sha256
from roughcli.surface.composite import counter_attrs
from roughcli.surface.sections import SectionChoice, describe_choice

__all__ = ["described", "run_attrs", "sweep_attrs", "areal_attrs", "areal_sweep_attrs", "edge_attrs", "form_attrs",
           "stress_attrs", "body_attrs"]

PAPER = ("Quintana Castillo, Luersen, Profito: Determination of contact pressure "
         "distribution on frictionless rough surfaces using an optimisation approach: a "
         "one-dimensional study")
AREAL_REFERENCES = ("Love (1929) doi:10.1098/rsta.1929.0009; Liu, Wang, Liu (2000) "
                    "doi:10.1016/S0043-1648(00)00427-0; Polonsky & Keer (1999) "
                    "doi:10.1016/S0043-1648(99)00113-1")


def _provenance(prep, command_line, title, references) -> dict:
    now = datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    cmd = command_line if command_line is not None else " ".join(sys.argv)
    return {"title": title, "Conventions": "CF-1.8", "source": f"roughcontact {__version__}",
            "history": f"{now}: {cmd}", "references": references}


def _input(prep) -> dict:
    cfg, hm = prep.config, prep.heightmap
    return {
        "input_file": str(prep.path),
        "input_sha256": (file_sha256(prep.path) if prep.path.is_file()
                         else "n/a (in-memory height map)"),
        "input_format": hm.metadata.get("format", ""),
        "input_height_unit": hm.metadata.get("height_unit", ""),
        "input_shape": f"{hm.ny} x {hm.nx}",
        "pixel_size_x_mm": hm.dx,
        "pixel_size_y_mm": hm.dy if np.isfinite(hm.dy) else "n/a (single profile)",
        **described(cfg, "input.level", "input.missing", "input.max_gap"),
    }


def body_attrs(prep) -> dict:
    """The two bodies, E' and the reduced radius (``--contact-modulus``: E' as given)."""
    cfg = prep.config
    given = cfg.bodies.contact_modulus is not None
    na = "n/a (--contact-modulus given)"
    return {
        "modulus1_Pa": na if given else cfg.body1.modulus,
        **described(cfg, "body1.poisson", "body1.radius", "body1.hardness"),
        "modulus2_Pa": na if given else cfg.body2.modulus,
        **described(cfg, "body2.poisson", "body2.radius"),
        "contact_modulus_MPa": prep.contact_modulus,
        "contact_modulus_rule": ("given (--contact-modulus)" if given else
                                 "2 / [(1 - nu1^2)/E1 + (1 - nu2^2)/E2] (SPEC Sec. 1; a "
                                 "rigid body, modulus inf, adds no compliance)"),
        "reduced_radius_mm": float(prep.radius),
    }


_BY_KEY = {p.dotted: p for p in PARAMS}


def described(cfg, *keys) -> dict:
    """The attributes that record these parameters of the run description as given: the
    name and the text for "not given" are declared with the parameter
    (:func:`roughcli.description.param`, ``attr`` and ``absent``)."""
    out = {}
    for key in keys:
        p = _BY_KEY[key]
        table, _, name = key.partition(".")
        value = getattr(getattr(cfg, table), name)
        out[p.attr] = p.absent if value is None else value
    return out


def _max_iter(cfg):
    return cfg.solver.max_iter if cfg.solver.max_iter else "default"


def run_attrs(prep, command_line: str | None = None) -> dict:
    """Global attributes of a section run: how the file was made, every parameter, the inputs."""
    cfg, hm = prep.config, prep.heightmap
    attrs = {
        **_provenance(prep, command_line, "roughcontact: elastic contact of rough-surface "
                      "sections (plane strain)", PAPER),
        **_input(prep),
        **form_attrs(prep),
        **body_attrs(prep),
        "control": "load" if prep.load is not None else "displacement",
        "g0_mm": prep.g0 if prep.g0 is not None else "solved per section",
        "g0_rule": prep.g0_rule if prep.load is None else "solved (load control)",
        "load_N_per_mm": prep.load if prep.load is not None else "n/a (displacement control)",
        **described(cfg, "loading.mean_pressure"),
        "reference_length_mm": prep.reference_length,
        "reference_length_source": prep.reference_length_source,
        **described(cfg, "loading.boundary"),
        "sections_chosen": describe_choice(SectionChoice(
            positions=cfg.sections.positions, every=cfg.sections.every,
            all=bool(cfg.sections.all)), ny=int(prep.heightmap.full_shape[0])),
        **described(cfg, "solver.name", "solver.tol"),
        "solver_max_iter": _max_iter(cfg),
        **stress_attrs(cfg),
        "contact_set": "nodes with p > 0 exactly (exact complementarity; half-width is the "
                       "half-extent of those nodes)",
    }
    if hm.metadata.get("dataset"):
        attrs["input_dataset"] = hm.metadata["dataset"]
    return attrs


def sweep_attrs(prep, control: str, steps, command_line: str | None = None) -> dict:
    """Global attributes of a sweep: those of ``solve`` plus how the curves were made."""
    attrs = run_attrs(prep, command_line)
    step_list = ", ".join(f"{v:.6g}" for v in steps)
    attrs.update(
        title="roughcontact: load sweep, contact curves of rough-surface sections (plane strain)",
        sweep_steps=int(np.asarray(steps).size),
        sweep_control=control,
        section_length_mm=float(prep.heightmap.nx * prep.heightmap.dx),
        load_N_per_mm=(f"per step: {step_list}" if control == "load"
                       else "n/a (displacement control)"),
        g0_mm=("solved per section and step" if control == "load" else f"per step: {step_list}"),
        g0_rule="solved (load control)" if control == "load" else "given per step",
        warm_start="each step starts from the frozen-set linear prediction from the "
                   "previous step (runs.sweep.predict_start; fast solver, clarabel ignores "
                   "it); after a failed step the next starts cold",
        stiffness_method="h 1' K_AA^-1 1 on the step's contact set A (frozen set, exact; "
                         "SPEC Sec. 12); depends on the reference length l like g0",
        stiffness_fd_check_method="|(F[i+1]-F[i])/(g0[i]-g0[i+1]) - k[i]| / k[i] where steps "
                                  "i and i+1 have the same contact set; NaN elsewhere",
        kappa_fit="least squares through the origin of contact_fraction against "
                  "pbar/(E* h'rms), E* = E'/2, pbar = F/L (L = n h), on the steps with "
                  "0 < contact_fraction <= 0.1 (at least 3; else NaN)",
        plastic_share=("plastic_length = h x count(p == H) and plastic_fraction = "
                       "plastic_length / section length per step (SPEC Sec. 10); the "
                       "stiffness excludes the plastic nodes (they carry the constant H)"
                       if prep.config.body1.hardness is not None
                       else "none (elastic: no --hardness)"),
    )
    return attrs


def areal_attrs(prep, command_line: str | None, solver: str, *, edge_threshold: float) -> dict:
    """Global attributes of an areal run (``prep`` a ``PreparedAreal``; its ``base`` the
    section set-up): the same blocks as a section run, with the areal loading and solver."""
    base = prep.base
    cfg, hm = base.config, base.heightmap
    attrs = {
        **_provenance(base, command_line, "roughcontact: areal (3D) elastic contact of a "
                      "rough surface", AREAL_REFERENCES),
        **_input(base),
        **form_attrs(base),
        **body_attrs(base),
        "mode": "areal",
        "control": "load" if prep.force is not None else "displacement",
        "g0_mm": prep.g0 if prep.g0 is not None else "solved (load control)",
        "g0_rule": (base.g0_rule if prep.force is None else "solved (load control)"),
        "mean_pressure_MPa": (prep.mean_pressure if prep.mean_pressure is not None
                              else "n/a (displacement control)"),
        "force_N": prep.force if prep.force is not None else "n/a (displacement control)",
        "map_area_mm2": hm.nx * hm.dx * hm.ny * hm.dy,
        **described(cfg, "loading.boundary", "body1.radius_y", "body2.radius_y"),
        "reduced_radius_x_mm": float(prep.radius_x),
        "reduced_radius_y_mm": float(prep.radius_y),
        "geometry": "gap = g0 + x^2/(2 Rx) + y^2/(2 Ry) - (z - z_ref), x and y from the map "
                    "centre; the y coordinate is from the first row, as for sections",
        "areal_solver": solver,
        "areal_kernel": "Love's cell kernel; free: zero-padded 2nx x 2ny FFT (DC-FFT); "
                        "periodic: symbol 4 / (E' |q|)",
        **described(cfg, "solver.tol"),
        "solver_max_iter": _max_iter(cfg),
        **described(cfg, "solver.memory_budget"),
        "memory_estimate_MiB": prep.memory_estimate_mib,
        **stress_attrs(cfg),
        "contact_set": "nodes with p > 0 exactly (exact complementarity)",
        "edge_load_window": 0.1,
        "edge_load_threshold": edge_threshold,
    }
    if hm.metadata.get("dataset"):
        attrs["input_dataset"] = hm.metadata["dataset"]
    if prep.section_rows.size:
        attrs.update({
            "section_solver": cfg.solver.name,
            "section_loading": ("load control: each section carries mean pressure x its "
                                "length" if prep.force is not None else
                                "displacement control: the areal gap's rigid approach on "
                                "the row, g0 + yc^2 / (2 Ry)"),
            "section_reference_length_mm": base.reference_length,
            "section_reference_length_source": base.reference_length_source,
        })
    return attrs


def areal_sweep_attrs(prep, control: str, steps, solver: str, command_line: str | None, *,
                      edge_threshold: float) -> dict:
    """Global attributes of an areal sweep: those of the areal mode plus the curves'."""
    attrs = areal_attrs(prep, command_line, solver, edge_threshold=edge_threshold)
    steps = np.asarray(steps)
    hm = prep.base.heightmap
    listed = ", ".join(f"{v:.6g}" for v in steps)
    area = hm.nx * hm.dx * hm.ny * hm.dy
    attrs.update(
        title="roughcontact: areal load sweep, contact curves of the whole map (3D)",
        control=control,
        sweep_steps=int(steps.size),
        sweep_control=control,
        mean_pressure_MPa=(f"per step: {listed}" if control == "load"
                           else "n/a (displacement control)"),
        force_N=(f"per step: mean pressure x {area:.6g} mm^2" if control == "load"
                 else "n/a (displacement control)"),
        g0_mm="solved per step" if control == "load" else f"per step: {listed}",
        g0_rule="solved (load control)" if control == "load" else "given per step",
        warm_start="each step starts from the frozen-set linear prediction from the "
                   "previous step (runs.areal_sweep.predict_areal_start, solve_areal "
                   "initial_pressure, no coarse-to-fine start); after a failed step the "
                   "next starts cold",
        stiffness_method="cell_area x 1' K_AA^-1 1 on the step's elastic contact nodes A "
                         "(0 < p < H; frozen set, exact; SPEC Sec. 12): Cholesky of K_AA up "
                         "to 3000 nodes, else PCG with K_AA by FFT and masking, its "
                         "variational value stopped once its error bound is 1e-10 of k",
        stiffness_fd_check_method="|(F[i+1]-F[i])/(g0[i]-g0[i+1]) - k[i]| / k[i] where steps "
                                  "i and i+1 have the same contact set; NaN elsewhere",
        kappa_fit="least squares through the origin of contact_fraction against "
                  "pbar/(E* h'rms), E* = E'/2, pbar = F / map area, h'rms the areal RMS "
                  "slope, on the steps with 0 < contact_fraction <= 0.1 (at least 3; else "
                  "NaN)",
        plastic_share=("plastic_fraction = count(p == H) / nodes per step (SPEC Sec. 10); the "
                       "stiffness excludes the plastic nodes (they carry the constant H)"
                       if prep.base.config.body1.hardness is not None
                       else "none (elastic: no --hardness)"),
    )
    return attrs


def edge_attrs(sections) -> dict:
    """Global attributes of the edge-loading check (SPEC-free heuristic, roughcli.contact.edge)."""
    from roughcli.contact.edge import DEFAULT_WINDOW, default_threshold, edge_warning

    shares = [(s.y, s.edge_load_share) for s in sections if math.isfinite(s.edge_load_share)]
    flagged = [y for y, share in shares if edge_warning(share) is not None]
    worst = max((share for _, share in shares), default=math.nan)
    least = min((share for _, share in shares if edge_warning(share) is not None),
                default=None)
    return {
        "edge_load_window": DEFAULT_WINDOW,
        "edge_load_threshold": default_threshold(),
        "edge_load_sections": ", ".join(f"{y:.6g}" for y in flagged) or "none",
        "edge_load_warning": (edge_warning(worst, least=least) or "none") if flagged
        else "none",
    }


def stress_attrs(cfg) -> dict:
    """Global attributes of the subsurface stress (none without --stress)."""
    if not cfg.stress.enabled:
        return {}
    return {"stress": "plane-strain half-space stresses in body 1 under each solved section, "
                      "superposed strip solutions (SPEC Sec. 11)",
            "stress_depth_mm": cfg.stress.depth if cfg.stress.depth is not None
            else ("auto: geometric from 1/20 of the narrowest to 3 x the widest contact "
                  "half-width of the run (uniform to length / 4 without contact)"),
            **described(cfg, "stress.points", "stress.friction"),
            "stress_poisson": cfg.body1.poisson}


def form_attrs(prep) -> dict:
    """Global attributes of the reference form, the despiking and the filter."""
    cfg, f, hm = prep.config, prep.form, prep.heightmap
    p = f.parameters
    out = {
        "form": f.kind,
        "form_rule": "--level rows: row means removed, then --form" if cfg.input.level == "rows"
        else ("--level none: nothing removed" if f.kind == "none" and cfg.input.level == "none"
              else ("--level mean: the mean height" if cfg.input.level == "mean"
                    else f"--form, fitted to {f.fitted_on}")),
        "form_radius_mm": f.radius if math.isfinite(f.radius) else "n/a",
        "form_terms": ", ".join(f.terms) or "none",
        "form_coefficients_mm": ", ".join(f"{c:.17g}" for c in f.coefficients) or "none",
        "levelling_offset_mm": p.get("offset", 0.0),
        "levelling_slope_x": p.get("slope_x", 0.0),
        "levelling_slope_y": p.get("slope_y", 0.0),
        "form_sq_mm": f.sq,
        "sq_mm": prep.sq,
        **described(cfg, "input.despike"),
        "filter": ("ISO 16610-21 Gaussian profile filter along x of each section"
                   if cfg.input.filtered else "none"),
        **described(cfg, "input.lambda_c", "input.lambda_s"),
        **counter_attrs(hm.metadata),  # the counter-face's map of a composite, if any
    }
    if cfg.input.filtered:
        a, b = prep.x_range
        out["filter_ends"] = cfg.input.filter_ends
        out["filter_x_range_mm"] = (f"{a * hm.dx:.9g} to {(a + hm.nx - 1) * hm.dx:.9g} "
                                    f"(from the map's first column; {hm.nx} points solved)")
        if prep.full_kernel_range is not None and cfg.input.filter_ends == "renormalise":
            c, d = prep.full_kernel_range
            out["filter_end_correction"] = (
                f"ISO 16610-28 renormalised weighting outside x = {c * hm.dx:.9g} to "
                f"{(d - 1) * hm.dx:.9g} mm")
    return out
