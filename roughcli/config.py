"""Run configuration: TOML file and/or flags, flags override the file.

``SCHEMA`` lists every key with its type, unit and default; ``configs/default.toml``
documents the same keys and a test keeps the two in step. An unknown key is an error that
suggests the closest valid one.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

from roughcli.errors import ConfigError, ParameterError

__all__ = ["SCHEMA", "LOADING_KEYS", "RunConfig", "load_config_file", "build_config"]

#: The loading keys, at most one of which is set: g0 (displacement control), load [N/mm]
#: and mean_pressure [MPa] (load control).
LOADING_KEYS = ("g0", "load", "mean_pressure")
LOADING_FLAGS = {"g0": "--g0 (mm)", "load": "--load (N/mm)", "mean_pressure": "--mean-pressure (MPa)"}

# section -> key -> (type, unit, default)
SCHEMA = {
    "body1": {
        "modulus": (float, "Pa", 210e9),
        "poisson": (float, "1", 0.3),
        "radius": (float, "mm", math.inf),
        # elastic-perfectly-plastic cap on the pressure (SPEC Sec. 10); None: elastic
        "hardness": (float, "MPa", None),
        "radius_y": (float, "mm", math.inf),  # y-z plane, areal mode only (SPEC Sec. 9)
    },
    "body2": {
        "modulus": (float, "Pa", 210e9),
        "poisson": (float, "1", 0.3),
        "radius": (float, "mm", math.inf),
        "radius_y": (float, "mm", math.inf),
    },
    "loading": {
        "g0": (object, "mm", "auto"),  # number, or "auto" = 0.2 Sq (paper Sec. 3.2)
        "load": (float, "N/mm", None),
        "mean_pressure": (float, "MPa", None),  # load control: F = pbar x area (or x length)
        "reference_length": (float, "mm", None),
        "boundary": (str, "", "free"),
    },
    "solver": {
        "name": (str, "", "fast"),
        "tol": (float, "1", 1e-9),
        "max_iter": (int, "", None),
        "workers": (int, "", None),
        "memory_budget": (float, "MiB", 2048.0),  # refuse sections / areal maps that need more
    },
    "input": {
        "pixel_size": (float, "mm", None),
        "height_unit": (str, "", None),
        "level": (str, "", "plane"),
        "dataset": (str, "", None),
        "length_unit": (str, "", None),
        "decimal": (str, "", None),  # "." or ","; None: detected from the text
        "channel": (str, "", None),
        "resample": (bool, "", False),
        "missing": (str, "", "interpolate"),
        "max_gap": (int, "points", 5),
        # form removed from the whole map: none, plane, poly:N (N <= 6), cylinder-x,
        # cylinder-y, sphere (roughcli.surface.form)
        "form": (str, "", "plane"),
        # ISO 16610-21/-61 Gaussian cut-offs (roughcli.surface.filters); None: no filter
        "lambda_c": (float, "mm", None),
        "lambda_s": (float, "mm", None),
        "filter_ends": (str, "", "renormalise"),
        # opt-in spike removal: threshold in robust standard deviations; None: off
        "despike": (float, "1", None),
    },
    "sections": {
        "positions": (list, "mm", None),
        "every": (int, "", None),
        "all": (bool, "", False),
    },
    # subsurface stress under each solved section (roughcli.contact.stress, SPEC Sec. 11)
    "stress": {
        "enabled": (bool, "", False),
        "depth": (float, "mm", None),  # None: 3 x the widest contact half-width of the run
        "points": (int, "", 100),
        "friction": (float, "1", 0.0),
    },
    # mixed-lubrication inputs of an areal sweep (roughcli.lubrication, SPEC Sec. 13)
    "flow": {
        "factors": (bool, "", False),  # flow factors phi_x, phi_y, phi_s per step
    },
    "output": {
        "fields": (bool, "", False),
        "compress": (bool, "", False),
    },
}


@dataclass(frozen=True)
class RunConfig:
    """Every parameter of a run, in the config's units (moduli in Pa, lengths in mm)."""

    values: dict = field(default_factory=dict)  # "section.key" -> value
    sources: dict = field(default_factory=dict)  # "section.key" -> "default"|"config"|"flag"

    def __getitem__(self, dotted: str):
        return self.values[dotted]

    def get(self, dotted, default=None):
        return self.values.get(dotted, default)

    def with_values(self, **dotted_values) -> RunConfig:
        values = dict(self.values)
        sources = dict(self.sources)
        for k, v in dotted_values.items():
            values[k.replace("__", ".")] = v
            sources[k.replace("__", ".")] = "flag"
        return replace(self, values=values, sources=sources)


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


def load_config_file(path) -> dict:
    """Read a TOML config into {"section.key": value}, refusing unknown keys."""
    path = Path(path)
    try:
        is_file = path.is_file()
    except OSError as exc:  # a name over the system's limit, a loop of links
        raise ConfigError(f"config file {str(path)[:80]!r}: {exc.strerror or exc}") from None
    if not is_file:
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
                close = difflib.get_close_matches(key, SCHEMA[section], n=1)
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
    # One loading key given on the command line replaces the others from the file.
    loading = [f"loading.{k}" for k in LOADING_KEYS]
    flagged = [k for k in loading if sources[k] == "flag"]
    if flagged:
        for k in loading:
            if k not in flagged:
                values[k] = None
    in_file = [k for k in loading if sources[k] == "config" and values[k] is not None]
    if len(in_file) > 1:
        raise ConfigError(f"the config sets both {' and '.join(in_file)}: keep one of them")
    if values["loading.g0"] == "auto" and any(values[k] is not None for k in loading[1:]):
        values["loading.g0"] = None
    cfg = RunConfig(values, sources)
    validate(cfg)
    return cfg


def plausibility_warnings(cfg: RunConfig) -> list[str]:
    """Values that are valid but probably a unit slip (the CLI prints them as warnings)."""
    out = []
    for body in ("body1", "body2"):
        e = cfg[f"{body}.modulus"]
        if e < 1e6:
            out.append(f"{body}.modulus = {e:g} Pa is implausibly small for a solid: moduli are "
                       f"in Pa (210e9 for steel), not GPa or MPa")
    return out


def validate(cfg: RunConfig) -> None:
    """Range checks of the physical and solver parameters, with the fix in the message."""
    for body in ("body1", "body2"):
        e = cfg[f"{body}.modulus"]
        if not (math.isfinite(e) and e > 0):
            raise ParameterError(f"{body}.modulus = {e!r} Pa is not a positive Young's modulus "
                                 f"(give it in Pa, e.g. 210e9 for steel)")
        nu = cfg[f"{body}.poisson"]
        if not (-1.0 < nu < 0.5):
            raise ParameterError(f"{body}.poisson = {nu!r} is outside (-1, 0.5): give Poisson's ratio, e.g. 0.3 for steel")
        r = cfg[f"{body}.radius"]
        if math.isnan(r) or r <= 0:
            raise ParameterError(f"{body}.radius = {r!r} mm must be positive (inf for a flat body)")
    hardness = cfg["body1.hardness"]
    if hardness is not None and not (math.isfinite(hardness) and hardness > 0):
        raise ParameterError(f"--hardness = {hardness!r} MPa must be a positive pressure "
                             f"(e.g. 2500 for grey cast iron); leave it out for elastic")
    given = [k for k in LOADING_KEYS if cfg[f"loading.{k}"] is not None]
    if len(given) > 1:
        raise ParameterError(f"give only one of {' and '.join(LOADING_FLAGS[k] for k in given)}")
    g0 = cfg["loading.g0"]
    if isinstance(g0, float) and not math.isfinite(g0):
        raise ParameterError(f"--g0 = {g0!r} mm is not finite")
    load = cfg["loading.load"]
    if load is not None and not (math.isfinite(load) and load >= 0):
        raise ParameterError(f"--load = {load!r} N/mm must be a non-negative force per length")
    mean_p = cfg["loading.mean_pressure"]
    if mean_p is not None and not (math.isfinite(mean_p) and mean_p >= 0):
        raise ParameterError(f"--mean-pressure = {mean_p!r} MPa must be a non-negative pressure")
    for body in ("body1", "body2"):
        r = cfg[f"{body}.radius_y"]
        if math.isnan(r) or r <= 0:
            raise ParameterError(f"{body}.radius_y = {r!r} mm must be positive (inf: flat along y)")
    if cfg["input.decimal"] not in (None, ".", ","):
        raise ParameterError(f"input.decimal = {cfg['input.decimal']!r} must be '.' or ','")
    budget = cfg["solver.memory_budget"]
    if not (math.isfinite(budget) and budget > 0):
        raise ParameterError(f"--memory-budget = {budget!r} MiB must be a positive size")
    ref = cfg["loading.reference_length"]
    if ref is not None and not (math.isfinite(ref) and ref > 0):
        raise ParameterError(f"--reference-length = {ref!r} mm must be positive")
    if cfg["loading.boundary"] not in ("free", "periodic"):
        raise ParameterError(f"loading.boundary = {cfg['loading.boundary']!r}: use free or periodic")
    if cfg["solver.name"] not in ("fast", "clarabel"):
        raise ParameterError(f"solver.name = {cfg['solver.name']!r}: use fast or clarabel")
    tol = cfg["solver.tol"]
    if not (0 < tol < 1):
        raise ParameterError(f"--tol = {tol!r} must lie in (0, 1)")
    if cfg["solver.max_iter"] is not None and cfg["solver.max_iter"] < 1:
        raise ParameterError("`max_iter` must be None or positive integer.")
    if cfg["solver.workers"] is not None and cfg["solver.workers"] < 1:
        raise ParameterError(f"--workers = {cfg['solver.workers']} must be at least 1")
    if cfg["input.missing"] not in ("interpolate", "error", "drop"):
        raise ParameterError(f"--missing {cfg['input.missing']!r}: use interpolate, error or drop")
    if cfg["input.max_gap"] < 0:
        raise ParameterError(f"--max-gap = {cfg['input.max_gap']} must be a number of points >= 0")
    if cfg["input.level"] not in ("plane", "mean", "none", "rows"):
        raise ParameterError(f"--level {cfg['input.level']!r}: use plane, mean, none or rows")
    from .surface.form import parse_form

    parse_form(cfg["input.form"])
    if cfg["input.level"] in ("mean", "none") and cfg.sources.get("input.form") != "default":
        raise ParameterError(f"--level {cfg['input.level']} replaces the form fit, and --form "
                             f"{cfg['input.form']} was given too: drop one (--level rows or "
                             "plane keep --form)")
    if cfg["stress.depth"] is not None and not (math.isfinite(cfg["stress.depth"])
                                                and cfg["stress.depth"] > 0):
        raise ParameterError(f"--stress-depth = {cfg['stress.depth']!r} mm must be a positive depth")
    if cfg["stress.points"] < 1:
        raise ParameterError(f"--stress-points = {cfg['stress.points']} must be at least 1")
    if not (math.isfinite(cfg["stress.friction"]) and cfg["stress.friction"] >= 0):
        raise ParameterError(f"--friction = {cfg['stress.friction']!r} must be a Coulomb "
                             "coefficient >= 0, e.g. 0.1")
    for key in ("lambda_c", "lambda_s"):
        lam = cfg[f"input.{key}"]
        if lam is not None and not (math.isfinite(lam) and lam > 0):
            raise ParameterError(f"--{key.replace('_', '-')} = {lam!r} mm must be a positive length")
    lc, ls = cfg["input.lambda_c"], cfg["input.lambda_s"]
    if lc is not None and ls is not None and not ls < lc:
        raise ParameterError(f"--lambda-s = {ls!r} mm must be shorter than --lambda-c = {lc!r} mm")
    if cfg["input.filter_ends"] not in ("renormalise", "discard"):
        raise ParameterError(f"input.filter_ends = {cfg['input.filter_ends']!r}: use renormalise "
                             "or discard")
    sigma = cfg["input.despike"]
    if sigma is not None and not (math.isfinite(sigma) and sigma > 0):
        raise ParameterError(f"--despike = {sigma!r} must be a positive number of robust "
                             "standard deviations, e.g. 5")
    ps = cfg["input.pixel_size"]
    if ps is not None and not (math.isfinite(ps) and ps > 0):
        raise ParameterError(f"--pixel-size = {ps!r} mm must be a positive length")
    if cfg["input.height_unit"] is not None:
        from roughcli.surface.heightmap import parse_unit

        parse_unit(cfg["input.height_unit"], "--height-unit")
