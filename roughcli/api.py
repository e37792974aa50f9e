"""A library API for notebooks and scripts: solve or sweep a map or a profile, get a Dataset.

:func:`solve_map` (``roughcontact solve``), :func:`solve_areal` (``solve --areal``),
:func:`sweep_map` (``roughcontact sweep``, also ``--areal``) and :func:`solve_profile`
run the CLI's pipelines and return the ``xarray.Dataset`` the CLI would write, without
touching the disk; ``ds.to_netcdf(...)`` writes it.

They take exactly the options of their command, named as on the CLI without the dashes
(``--lambda-c`` -> ``lambda_c``, ``--all-sections`` -> ``all_sections``), in the CLI's units
(lengths in mm, moduli in Pa, E' and pressures in MPa, forces per unit length in N/mm); a
value left out takes the CLI's default (or the ``config`` file's). The options come from
the run description (:mod:`roughcli.description`), so an option added there is an option
of the CLI and of these functions alike; :func:`options_of` lists them. A refused value is
named by its keyword (```modulus1` = -5.0 Pa is not a positive Young's modulus ...``), as
the CLI names its flag.
"""

from __future__ import annotations

import math
import re
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from roughcli.config import build_from_options
from roughcli.description import cli_params, name_given
from roughcli.errors import ParameterError, RoughContactError, reraise_reworded
from roughcli.surface.heightmap import HeightMap

__all__ = ["solve_map", "solve_areal", "sweep_map", "solve_profile", "options_of", "OPTIONS"]

#: The options of ``solve`` and ``sweep`` that only the command line has: where the file
#: goes and what is printed (the API returns the Dataset instead).
CLI_ONLY = frozenset({"output", "overwrite", "fmt", "summary", "json_output", "strict",
                      "all_rows", "quiet", "debug", "help"})


def options_of(command: str) -> tuple[str, ...]:
    """The keyword options of the API entry for ``command`` ("solve" or "sweep")."""
    own = {"solve": ("config", "areal"),
           "sweep": ("config", "areal", "loads", "approaches", "mean_pressures")}[command]
    return own + tuple(p.name for p in cli_params(command))


#: keyword -> config key (``section.key``) of every run option of :func:`solve_map`.
OPTIONS = {p.name: p.dotted for p in cli_params("solve")}

_COMMAND_LINE = "roughcli.{}(...)"


@contextmanager
def _keywords(options: dict):
    """A refusal of a value given as a keyword names the keyword (`modulus1`), not its
    config key (body1.modulus) or flag (--modulus1) as the CLI's messages do."""
    try:
        yield
    except RoughContactError as exc:
        given = {k for k, v in options.items() if v is not None}
        reraise_reworded(exc, name_given(str(exc), given, lambda p: f"`{p.name}`"))


def solve_map(source: str | Path | HeightMap, *, config: str | Path | None = None,
              areal: bool = False, **options):
    """Solve chosen y-sections of a height map, like ``roughcontact solve``.

    Parameters
    ----------
    source : path or HeightMap
        A height-map file in any format ``roughcontact`` reads, or a
        :class:`~roughcli.surface.heightmap.HeightMap` in memory (heights in mm).
    config : path, optional
        A TOML config, as ``--config``; the keyword options override it.
    areal : bool
        Solve the whole map as one areal contact (:func:`solve_areal`).
    **options
        Every option of ``roughcontact solve`` (:func:`options_of`): ``sections``
        (y positions in mm, a sequence or ``"0,0.2"``, or ``"all"``), ``load`` [N/mm],
        ``g0`` [mm] or ``"auto"``, ``mean_pressure`` [MPa], ``modulus1`` [Pa] (``inf``:
        rigid), ``contact_modulus`` [MPa], ``hardness`` [MPa], ``form``, ``lambda_c``
        [mm], ``channel``, ``stress`` (bool), ``fields`` (bool), ...

    Returns
    -------
    xarray.Dataset
        The Dataset ``roughcontact solve`` writes (dimension ``section``; with
        ``fields=True`` also the arrays along ``x``).
    """
    if areal:
        return solve_areal(source, config=config, **options)
    from roughcli.runs.pipeline import run

    with _keywords(options):
        cfg = build_from_options(config, command="solve", **options)
        return run(source, cfg, command_line=_COMMAND_LINE.format("solve_map")).dataset


def solve_areal(source: str | Path | HeightMap, *, config: str | Path | None = None,
                **options):
    """Solve the whole map as one areal (3D) contact, like ``roughcontact solve --areal``.

    Takes the options of :func:`solve_map` (``mean_pressure`` [MPa] or ``g0`` [mm];
    ``radius_y1``/``radius_y2`` [mm]; ``sections`` also solves those rows as sections,
    compared) and returns the Dataset ``solve --areal`` writes.
    """
    from roughcli.runs.areal import prepare_areal, run_areal

    with _keywords(options):
        cfg = build_from_options(config, command="solve", areal=True, **options)
        prep = prepare_areal(source, cfg)
        return run_areal(prep, command_line=_COMMAND_LINE.format("solve_areal")).to_dataset()


def sweep_map(source: str | Path | HeightMap, *, loads=None, approaches=None,
              mean_pressures=None, areal: bool = False, config: str | Path | None = None,
              **options):
    """Sweep chosen sections (or, with ``areal``, the whole map) over loads or approaches,
    like ``roughcontact sweep``; returns the Dataset of contact curves it writes.

    Parameters
    ----------
    loads : sequence of float [N/mm] or text ("1:100:log12"), optional
        Section loads (load control).
    approaches : sequence of float [mm] or text, optional
        Rigid approaches g0 (displacement control).
    mean_pressures : sequence of float [MPa] or text, optional
        ``areal`` only: mean pressures over the map (load control).
    areal : bool
        Sweep the whole map as one areal contact.
    config : path, optional
        A TOML config, as ``--config``.
    **options
        Every run option of ``roughcontact sweep`` (:func:`options_of`).
    """
    from roughcli.runs.sweep import parse_steps

    given = {k: v for k, v in (("loads", loads), ("approaches", approaches),
                               ("mean_pressures", mean_pressures)) if v is not None}
    if areal and "loads" in given:
        raise ParameterError("`loads` are section loads in N/mm: with areal=True give "
                             "`mean_pressures` (MPa) or `approaches` (mm)")
    if not areal and "mean_pressures" in given:
        raise ParameterError("`mean_pressures` is the areal sweep's loading: add areal=True, "
                             "or give `loads` (N/mm) for sections")
    if len(given) != 1:
        raise ParameterError("give exactly one of `loads`, `approaches` and `mean_pressures`")
    (name, values), = given.items()
    steps = (parse_steps(values, f"`{name}`") if isinstance(values, str)
             else [float(v) for v in np.atleast_1d(np.asarray(values, dtype=float))])
    loaded = name != "approaches"
    line = _COMMAND_LINE.format("sweep_map")
    with _keywords(options):
        cfg = build_from_options(config, command="sweep", areal=areal, **options)
        if areal:
            from roughcli.runs.areal_sweep import check_areal_steps, run_areal_sweep

            control, steps = check_areal_steps(steps if loaded else None,
                                               None if loaded else steps)
            kwargs = {"mean_pressures": steps} if control == "load" else {"approaches": steps}
            return run_areal_sweep(source, cfg, command_line=line, **kwargs)
        from roughcli.runs.sweep import check_steps, run_sweep

        control, steps = check_steps(steps if loaded else None, None if loaded else steps)
        kwargs = {"loads": steps} if control == "load" else {"approaches": steps}
        return run_sweep(source, cfg, command_line=line, **kwargs)


def solve_profile(x, z, *, load: float | None = None, g0: float | None = None,
                  radius: float = math.inf, modulus: float = 210e9, poisson: float = 0.3,
                  counter_radius: float = math.inf, counter_modulus: float | None = None,
                  counter_poisson: float | None = None, solver: str = "fast",
                  level: str = "plane", **options):
    """Solve one profile z(x) pressed against a flat or curved counter-body.

    Parameters
    ----------
    x : array_like, shape (n,) [mm]
        Uniformly spaced positions (only the spacing is used).
    z : array_like, shape (n,) [mm]
        Heights of the rough body.
    load : float [N/mm], optional
        Normal force per unit length (load control).
    g0 : float [mm], optional
        Rigid approach (displacement control). Exactly one of ``load`` and ``g0``.
    radius : float [mm]
        Radius of the rough body (inf: flat).
    modulus : float [Pa], poisson : float [1]
        Elastic constants of the rough body.
    counter_radius : float [mm]
        Radius of the counter-body (inf: flat).
    counter_modulus : float [Pa], counter_poisson : float [1], optional
        Elastic constants of the counter-body (default: the rough body's; ``inf``: rigid).
    solver : {"fast", "clarabel"}
    level : {"plane", "mean", "none"}
        Reference removed from z first, as ``--level`` (default: plane, the CLI's).
    **options
        Further options of :func:`solve_map` (``tol``, ``max_iter``,
        ``reference_length``, ``boundary``, ``hardness``, ``stress``, ``fields``, ...).

    Returns
    -------
    xarray.Dataset
        One section, with the fields (pressure, gaps, displacement) along ``x``.
    """
    x = np.asarray(x, dtype=float)
    z = np.asarray(z, dtype=float)
    if x.ndim != 1 or z.shape != x.shape or x.size < 2:
        raise ParameterError(f"`x` and `z` must be 1-D of the same length >= 2, got shapes "
                             f"{x.shape} and {z.shape}")
    steps = np.diff(x)
    dx = float(np.mean(steps))
    if not (dx > 0 and np.allclose(steps, dx, rtol=1e-6, atol=0)):
        raise ParameterError("`x` must be increasing with a uniform spacing (mm): resample "
                             "the profile first")
    if (load is None) == (g0 is None):
        raise ParameterError("give exactly one of `g0` (mm) and `load` (N/mm)")
    hm = HeightMap(z[np.newaxis, :], dx=dx, dy=math.nan,
                   metadata={"format": "array", "height_unit": "mm"})
    options.setdefault("fields", True)
    if options.get("contact_modulus") is None:
        options.update(modulus1=modulus,
                       modulus2=modulus if counter_modulus is None else counter_modulus)
    # a refusal names this function's keywords (`modulus`), not solve_map's (`modulus1`)
    own = {"radius1": "radius", "poisson1": "poisson", "modulus1": "modulus",
           "radius2": "counter_radius",
           "poisson2": "poisson" if counter_poisson is None else "counter_poisson",
           "modulus2": "modulus" if counter_modulus is None else "counter_modulus"}
    try:
        return solve_map(hm, load=load, g0=g0, radius1=radius, poisson1=poisson,
                         radius2=counter_radius,
                         poisson2=poisson if counter_poisson is None else counter_poisson,
                         solver=solver, level=level, **options)
    except ParameterError as exc:
        text = re.sub(r"`(radius|poisson|modulus)([12])`",
                      lambda m: f"`{own[m.group(1) + m.group(2)]}`", str(exc))
        if text == str(exc):
            raise
        raise ParameterError(text) from exc
