"""Run configuration: TOML file and/or flags, flags override the file.

The keys, types, units and defaults are those of the typed description of a run
(:mod:`roughcli.description`; ``SCHEMA`` is generated from it); ``configs/default.toml``
documents the same keys and a test keeps the two in step. An unknown key is an error that
suggests the closest valid one. :func:`build_config` returns a validated
:class:`~roughcli.description.RunDescription` (``RunConfig`` is its former name).
"""

from __future__ import annotations

import difflib
import math
import tomllib
from pathlib import Path

from roughcli.description import (
    LOADING_FLAGS,
    LOADING_KEYS,
    PARAMS,
    SCHEMA,
    RunDescription,
    cli_params,
    from_values,
)
from roughcli.errors import ConfigError, ParameterError

__all__ = ["SCHEMA", "LOADING_KEYS", "RunConfig", "RunDescription", "load_config_file",
           "build_config", "plausibility_warnings", "build_from_options", "OPTION_PARAMS"]

#: The former name of the run description (dotted reads ``cfg["body1.modulus"]`` still work).
RunConfig = RunDescription


def _all_keys():
    return [f"{s}.{k}" for s, keys in SCHEMA.items() for k in keys]


def _coerce(section, key, value, where):
    typ, unit, _ = SCHEMA[section][key]
    name = f"{section}.{key}"
    if value is None:
        return None
    if typ is float:
        if isinstance(value, str) and value.strip().lower() in ("inf", "infinity"):
            return math.inf
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}: `{name}` must be a number{f' in {unit}' if unit not in ('', '1') else ''}, got {value!r}")
        return float(value)
    if typ is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: `{name}` must be an integer, got {value!r}")
        return value
    if typ is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: `{name}` must be true or false, got {value!r}")
        return value
    if typ is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: `{name}` must be a string, got {value!r}")
        return value
    if typ is list:
        if not isinstance(value, list) or not all(isinstance(v, (int, float)) for v in value):
            raise ConfigError(f"{where}: `{name}` must be a list of numbers in {unit}, got {value!r}")
        if not value:
            raise ConfigError(f"{where}: `{name}` is an empty list: give positions in {unit}, "
                              f"e.g. [0, 0.2], or leave the key out")
        return tuple(float(v) for v in value)
    # g0: a number or "auto"
    if isinstance(value, str) and value == "auto":
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where}: `{name}` must be a number in mm or \"auto\", got {value!r}")
    return float(value)


#: Keys people write for a quantity, by meaning (spelling alone suggested `poisson` for
#: `young`): other spellings -> the key of the schema.
KEY_ALIASES = {
    "modulus": ("young", "youngs_modulus", "young_modulus", "e", "elastic_modulus",
                "e_modulus", "emod"),
    "poisson": ("nu", "poisson_ratio", "poissons_ratio", "v"),
    "radius": ("r", "curvature_radius", "radius_x", "rx"),
    "radius_y": ("ry",),
    "hardness": ("h", "yield", "yield_pressure"),
    "g0": ("gap", "initial_gap", "approach", "separation"),
    "load": ("force", "f", "normal_load", "line_load"),
    "mean_pressure": ("pressure", "pbar", "p_mean", "nominal_pressure"),
    "pixel_size": ("dx", "spacing", "step", "pixel", "resolution"),
    "height_unit": ("z_unit", "unit", "units"),
    "positions": ("y", "sections", "rows", "y_positions"),
    "name": ("solver", "method"),
    "workers": ("jobs", "processes", "n_jobs", "threads"),
}


def _by_meaning(section: str, key: str) -> list[str]:
    """The schema key of ``section`` that ``key`` means (an alias), as a one-item list."""
    k = key.lower().replace("-", "_").replace("'", "")
    return [name for name, aliases in KEY_ALIASES.items()
            if k in aliases and name in SCHEMA[section]][:1]


def load_config_file(path) -> dict:
    """Read a TOML config into {"section.key": value}, refusing unknown keys."""
    path = Path(path)
    try:
        is_file = path.is_file()
    except OSError as exc:  # a name over the system's limit, a loop of links
        raise ConfigError(f"config file {str(path)[:80]!r}: {exc.strerror or exc}") from None
    if not is_file:
        if path.is_dir():
            raise ConfigError(f"--config {str(path)!r} is a folder: give a TOML file "
                              f"(e.g. configs/default.toml)")
        raise ConfigError(f"config file {str(path)!r} does not exist")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"config {path.name!r} is not valid TOML: {exc}") from None
    except RecursionError:  # tomllib recurses once per level of nested arrays/tables
        raise ConfigError(f"config {path.name!r} is nested too deeply to be a roughcontact "
                          f"config: use the tables [body1], [loading], ... of the README") from None
    out = {}
    where = f"config {path.name!r}"
    for section, table in data.items():
        if section not in SCHEMA:
            close = difflib.get_close_matches(section, SCHEMA, n=1)
            hint = f"; did you mean [{close[0]}]?" if close else f"; valid: {', '.join(SCHEMA)}"
            raise ConfigError(f"{where}: unknown section [{section}]{hint}")
        if not isinstance(table, dict):
            raise ConfigError(f"{where}: [{section}] must be a table")
        for key, value in table.items():
            if key not in SCHEMA[section]:
                close = _by_meaning(section, key) or difflib.get_close_matches(
                    key, SCHEMA[section], n=1)
                if not close:
                    close = [k.split(".")[1] for k in difflib.get_close_matches(
                        f"{section}.{key}", _all_keys(), n=1)]
                hint = f"; did you mean {close[0]!r}?" if close else ""
                raise ConfigError(f"{where}: unknown key {key!r} in [{section}]{hint}")
            out[f"{section}.{key}"] = _coerce(section, key, value, where)
    return out


def build_config(config_file=None, **flags) -> RunConfig:
    """Defaults, then the config file, then flags (``section__key=value``, None = unset)."""
    values = {f"{s}.{k}": spec[2] for s, keys in SCHEMA.items() for k, spec in keys.items()}
    sources = dict.fromkeys(values, "default")
    if config_file is not None:
        for k, v in load_config_file(config_file).items():
            values[k] = v
            sources[k] = "config"
    for k, v in flags.items():
        dotted = k.replace("__", ".")
        if dotted not in values:
            raise ConfigError(f"unknown option {dotted!r}")
        if v is not None:
            section, key = dotted.split(".")
            values[dotted] = _coerce(section, key, v, "command line")
            sources[dotted] = "flag"
    # --contact-modulus on the command line replaces the file's moduli, and a modulus flag
    # the file's contact_modulus (as a loading flag replaces the file's loading).
    moduli, cm = ("body1.modulus", "body2.modulus"), "bodies.contact_modulus"
    if sources[cm] == "flag" and values[cm] is not None:
        for k in moduli:
            if sources[k] == "config":
                values[k], sources[k] = SCHEMA[k.split(".")[0]]["modulus"][2], "default"
    elif sources[cm] == "config" and any(sources[k] == "flag" for k in moduli):
        values[cm], sources[cm] = None, "default"
    # One loading key given on the command line replaces the others from the file.
    loading = [f"loading.{k}" for k in LOADING_KEYS]
    flagged = [k for k in loading if sources[k] == "flag"]
    if len(flagged) > 1:
        raise ParameterError(f"give only one of "
                             f"{' and '.join(LOADING_FLAGS[k.split('.')[1]] for k in flagged)}")
    if flagged:
        for k in loading:
            if k not in flagged:
                values[k] = None
    in_file = [k for k in loading if sources[k] == "config" and values[k] is not None]
    if len(in_file) > 1:
        raise ConfigError(f"the config sets both {' and '.join(in_file)}: keep one of them")
    if values["loading.g0"] == "auto" and any(values[k] is not None for k in loading[1:]):
        values["loading.g0"] = None
    return from_values(values, sources)


def plausibility_warnings(cfg: RunDescription) -> list[str]:
    """Values that are valid but probably a unit slip (the CLI prints them as warnings):
    :func:`roughcli.plausibility.material_warnings` of the moduli and the hardness."""
    from .plausibility import material_warnings

    return material_warnings(cfg.body1.modulus, cfg.body2.modulus, cfg.body1.hardness)


#: option name (the CLI's, without dashes) -> its parameter of the description
OPTION_PARAMS = {p.name: p for p in PARAMS}
#: messages of the rules on the options of a command (the CLI and the API say the same)
ONE_SECTION_CHOICE = "give only one of --sections, --every and --all-sections"
RADIUS_Y_WITHOUT_AREAL = ("--radius-y1/--radius-y2 are the y-z radii of the areal mode: add "
                          "--areal, or drop them")
LOAD_WITH_AREAL = ("--load is a section load in N/mm: with --areal give --mean-pressure MPA "
                   "(the mean pressure over the map) or --g0 MM")


def build_from_options(config_file=None, *, command: str = "solve", areal: bool = False,
                       **options) -> RunDescription:
    """The run description from options named as on the CLI (``modulus1=``, ``lambda_c=``).

    What ``roughcontact <command>`` does with its flags, for the library API
    (:mod:`roughcli.api`) and the CLI alike: defaults < ``config_file`` < options (None:
    not given). ``sections`` may be text (``"0,0.2"``), a sequence of positions in mm, or
    ``"all"``; a section choice replaces the config's entirely. ``g0`` is a length in mm
    or ``"auto"``. Raises :class:`~roughcli.errors.ParameterError` naming an unknown
    option, or one that ``command`` does not take.
    """
    from roughcli.surface.sections import parse_positions

    allowed = {p.name for p in cli_params(command)}
    unknown = sorted(set(options) - allowed)
    if unknown:
        raise ParameterError(f"unknown option(s) {', '.join(map(repr, unknown))} of {command}: "
                             f"use one of {', '.join(sorted(allowed))}")
    options = {k: (v.value if hasattr(v, "value") and not isinstance(v, (int, float)) else v)
               for k, v in options.items()}
    sections = options.pop("sections", None)
    every = options.pop("every", None)
    all_sections = bool(options.pop("all_sections", None))
    if isinstance(sections, str) and sections.strip() == "all":
        sections, all_sections = None, True
    if sum([sections is not None, every is not None, all_sections]) > 1:
        raise ParameterError(ONE_SECTION_CHOICE)
    if not areal and (options.get("radius_y1") is not None or options.get("radius_y2") is not None):
        raise ParameterError(RADIUS_Y_WITHOUT_AREAL)
    if areal and options.get("load") is not None:
        raise ParameterError(LOAD_WITH_AREAL)
    shift = options.get("counter_shift")
    if isinstance(shift, str):  # --counter-shift X,Y (the description refuses a bad one)
        try:
            options["counter_shift"] = [float(v) for v in shift.split(",")]
        except ValueError:
            raise ParameterError(f"--counter-shift {shift!r}: give two lengths X,Y in mm, "
                                 f"e.g. 0.1,0") from None
    elif shift is not None:  # the API's (X, Y)
        options["counter_shift"] = list(shift)
    if options.get("counter") is not None:
        options["counter"] = str(options["counter"])
    g0 = options.get("g0")
    if isinstance(g0, str) and g0 != "auto":
        try:
            options["g0"] = float(g0)
        except ValueError:
            raise ParameterError(f"--g0 {g0!r} is not a length in mm (or 'auto')") from None
    flags = {OPTION_PARAMS[k].dotted.replace(".", "__"): v for k, v in options.items()}
    positions = None
    if sections is not None:
        positions = (parse_positions(sections) if isinstance(sections, str)
                     else tuple(float(v) for v in sections))
    chosen = sections is not None or every is not None or all_sections
    extra = {}
    if chosen:
        extra = dict(sections__positions=list(positions) if positions else None,
                     sections__every=every, sections__all=all_sections or None)
    cfg = build_config(config_file, **flags, **extra)
    if chosen:
        cfg = cfg.with_values(sections__positions=positions, sections__every=every,
                              sections__all=all_sections)
    return cfg
