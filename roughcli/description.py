"""One typed description of a run: every parameter declared once, validated once.

A run is a :class:`RunDescription`, a frozen dataclass of frozen section dataclasses that
mirror the TOML tables: ``body1`` (:class:`RoughBody`), ``body2`` (:class:`Body`),
``bodies`` (:class:`BodyPair`), ``loading``, ``solver``, ``input``
(:class:`SurfacePreparation`), ``sections``, ``stress`` and ``output``. Each field is
declared with :func:`param`, which records its unit, help text, CLI flag and the commands
that take it; from those declarations come

- the TOML keys (``[section] key``, :data:`SCHEMA`, checked against
  ``configs/default.toml`` by a test),
- the CLI options of ``solve``, ``batch`` and ``sweep`` (:mod:`roughcli.cli._options`
  builds the Typer signature from :func:`cli_params`),
- the keywords of the library API (:mod:`roughcli.api`: the CLI parameter names),
- the run's typed attributes (``cfg.body1.hardness``), which
  :mod:`roughcli.results.attrs` turns into the output attributes.

Each rule is checked once, in the ``__post_init__`` of the dataclass that owns the value
(cross-table rules in :class:`RunDescription`), with one message per rule.

Adding a parameter: one :func:`param` field in the section class below, e.g. in
:class:`SurfacePreparation`::

    detrend: bool = param(False, "", "Remove each row's linear trend (default: no).",
                          switch="--detrend/--no-detrend", attr="detrend")

Its rule, if any, goes in that class's ``__post_init__`` (one ``ParameterError`` message);
its line goes in ``configs/default.toml`` and a valid value in ``VALUES`` of
``tests/test_description.py`` (both tests fail until then). The CLI flag of ``solve``,
``batch`` and ``sweep`` (``commands=`` narrows that), the TOML key ``[input] detrend``, the
API keyword ``detrend=`` and, with ``attr``, the result attribute follow; the code reads it
as ``cfg.input.detrend``.
"""

from __future__ import annotations

import math
import re
from dataclasses import MISSING, dataclass, field, fields, replace
from typing import Any

from roughcli.errors import ParameterError, SectionError

__all__ = ["param", "Param", "Body", "RoughBody", "CounterBody", "BodyPair", "Loading", "Solver",
           "SurfacePreparation", "Sections", "Stress", "Output", "Flow", "RunDescription", "SCHEMA",
           "PARAMS", "cli_params", "LOADING_KEYS", "LOADING_FLAGS", "check_hardness",
           "COMMANDS"]

#: The commands whose options come from the description.
COMMANDS = ("solve", "batch", "sweep")
ALL = COMMANDS
NO_SWEEP = ("solve", "batch")
SOLVE_SWEEP = ("solve", "sweep")

#: The loading keys, at most one of which is set: g0 (displacement control), load [N/mm]
#: and mean_pressure [MPa] (load control).
LOADING_KEYS = ("g0", "load", "mean_pressure")
LOADING_FLAGS = {"g0": "--g0 (mm)", "load": "--load (N/mm)", "mean_pressure": "--mean-pressure (MPa)"}


def param(default, unit: str, help: str, *, flag: str | None = None, commands=ALL,
          choices: tuple | None = None, switch: str | None = None, cli_type: Any = None,
          cli_help: dict | None = None, attr: str | None = None, absent: str | None = None):
    """A field of the description with its metadata.

    Parameters
    ----------
    default : the built-in default (None: unset)
    unit : str
        "" for none, "1" for dimensionless.
    help : str
        The CLI help (states the default and the unit); ``{body}`` and ``{n}`` are
        filled for the two bodies.
    flag : str, optional
        The CLI flag, e.g. ``"--modulus{n}"``; default ``--`` + the key with dashes.
        The CLI/API keyword is the flag without dashes, ``-`` -> ``_``.
    commands : tuple of str
        Which of :data:`COMMANDS` take the option.
    choices : tuple of str, optional
        The allowed values (a Typer Enum on the CLI).
    switch : str, optional
        A boolean's on/off flag pair, e.g. ``"--stress/--no-stress"``.
    cli_type : type, optional
        The CLI's type where it differs from the value's (``--g0`` is text: a number or
        ``auto``; ``--sections`` is text: comma-separated positions).
    cli_help : dict, optional
        command -> help where one command says more (``--workers``).
    attr : str, optional
        The global attribute of the result file that records the value as given (e.g.
        ``"poisson{n}"``; :func:`roughcli.results.attrs.described` writes it).
    absent : str, optional
        That attribute's text when the value is None ("none (elastic)").
    """
    return field(default=default, metadata={"unit": unit, "help": help, "flag": flag,
                                            "commands": commands, "choices": choices,
                                            "switch": switch, "cli_type": cli_type,
                                            "cli_help": cli_help or {}, "attr": attr,
                                            "absent": absent})


def check_hardness(value, name: str = "--hardness") -> float | None:
    """The one rule of the hardness H [MPa]: None (elastic) or a finite positive pressure."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
            math.isfinite(value) and value > 0):
        raise ParameterError(f"{name} = {value!r} MPa must be a positive pressure "
                             f"(e.g. 2500 for grey cast iron); leave it out for elastic")
    return float(value)


def _positive_length(value, flag):
    if value is not None and not (math.isfinite(value) and value > 0):
        raise ParameterError(f"{flag} = {value!r} mm must be a positive length")


def _choice(obj, name, message):
    value = getattr(obj, name)
    spec = {f.name: f for f in fields(obj)}[name]
    if value is not None and value not in spec.metadata["choices"]:
        raise ParameterError(message.format(value=value))


@dataclass(frozen=True)
class Body:
    """An elastic body: the counter-body ``[body2]`` (the rough body adds a hardness)."""

    modulus: float = param(210e9, "Pa", "Young's modulus of the {body} in Pa (default: 2.1e11; "
                           "inf: rigid).", flag="--modulus{n}")
    poisson: float = param(0.3, "1", "Poisson's ratio of the {body} (dimensionless; default: 0.3).",
                           flag="--poisson{n}", attr="poisson{n}")
    radius: float = param(math.inf, "mm", "Radius of the {body} in mm (default: inf, flat).",
                          flag="--radius{n}", attr="radius{n}_mm")
    radius_y: float = param(math.inf, "mm", "Radius of the {body} in the y-z plane in mm, "
                            "--areal only (default: inf{flat_y}).", flag="--radius-y{n}",
                            attr="radius_y{n}_mm")
    # thermal conductivity for the contact conductance (SPEC Sec. 13); None: none
    conductivity: float | None = param(
        None, "W/(m K)", "Thermal conductivity of the {body} in W/(m K): with the other body's, "
        "the contact conductance per step (SPEC Sec. 13; default: none).",
        flag="--conductivity{n}", commands=SOLVE_SWEEP)

    #: "body1" or "body2" (the messages name the table)
    _table = "body2"

    def __post_init__(self):
        body = self._table
        e = self.modulus
        if not (e > 0) or math.isnan(e):
            raise ParameterError(f"{body}.modulus = {e!r} Pa is not a positive Young's modulus "
                                 f"(give it in Pa, e.g. 210e9 for steel)")
        nu = self.poisson
        if not (-1.0 < nu <= 0.5):  # 0.5: incompressible (elastomers); E' stays finite
            raise ParameterError(f"{body}.poisson = {nu!r} is outside (-1, 0.5]: give Poisson's "
                                 f"ratio, e.g. 0.3 for steel, 0.5 for rubber")
        r = self.radius
        if math.isnan(r) or r <= 0:
            raise ParameterError(f"{body}.radius = {r!r} mm must be positive (inf for a flat body)")
        r = self.radius_y
        if math.isnan(r) or r <= 0:
            raise ParameterError(f"{body}.radius_y = {r!r} mm must be positive (inf: flat along y)")

    @property
    def rigid(self) -> bool:
        return math.isinf(self.modulus)


@dataclass(frozen=True)
class RoughBody(Body):
    """The rough body ``[body1]`` (the height map), with its optional hardness."""

    # elastic-perfectly-plastic cap on the pressure (SPEC Sec. 10); None: elastic
    hardness: float | None = param(None, "MPa", "Hardness of the rough body in MPa: caps the "
                                   "pressure (elastic-perfectly-plastic); default none (elastic).",
                                   flag="--hardness", attr="hardness1_MPa",
                                   absent="none (elastic)")
    _table = "body1"

    def __post_init__(self):
        super().__post_init__()
        check_hardness(self.hardness)


@dataclass(frozen=True)
class CounterBody(Body):
    """The counter-body ``[body2]``: smooth, or the counter-face's measured map (rough on
    rough, solved as the composite z = z1 + z2 against a flat, SPEC Sec. 13)."""

    surface: str | None = param(
        None, "", "The counter-face's measured map (ring against liner): solved as the composite "
        "z = z1 + z2 against a flat, read and form-removed like the input (default: none, a "
        "smooth counter-body).", flag="--counter", commands=SOLVE_SWEEP)
    shift: tuple | None = param(
        None, "mm", "X,Y in mm: where the counter's first pixel sits in the input's frame "
        "(default: 0,0).", flag="--counter-shift", commands=SOLVE_SWEEP, cli_type=str)
    _table = "body2"

    def __post_init__(self):
        super().__post_init__()
        shift = self.shift
        if shift is not None:
            try:
                shift = tuple(float(v) for v in shift)
            except (TypeError, ValueError):
                shift = None
            if shift is None or len(shift) != 2 or not all(math.isfinite(v) for v in shift):
                raise ParameterError(f"--counter-shift (body2.shift) = {list(self.shift)!r}: give two "
                                     f"lengths X,Y in mm, e.g. 0.1,0")
            object.__setattr__(self, "shift", shift)
            if self.surface is None:
                raise ParameterError("--counter-shift (body2.shift) places the counter-face's "
                                     "map: give --counter FILE (body2.surface) too, or drop the "
                                     "shift")


@dataclass(frozen=True)
class BodyPair:
    """``[bodies]``: what belongs to the pair, the contact modulus E' given directly."""

    contact_modulus: float | None = param(
        None, "MPa", "Contact modulus E' = 2 / [(1 - nu1^2)/E1 + (1 - nu2^2)/E2] in MPa, given "
        "directly instead of --modulus1/--modulus2 (SPEC Sec. 1; default: from the moduli).")

    def __post_init__(self):
        e = self.contact_modulus
        if e is not None and not (math.isfinite(e) and e > 0):
            raise ParameterError(f"--contact-modulus = {e!r} MPa must be a finite positive "
                                 f"modulus E' (230769 for steel on steel)")


@dataclass(frozen=True)
class Loading:
    """``[loading]``: displacement or load control, the logarithm's length, the boundary."""

    g0: float | str | None = param(
        "auto", "mm", "Initial gap g0 in mm at the reference point before loading (displacement "
        "control): positive = the bodies are apart and only peaks above it touch, negative = "
        "interference; or 'auto' = 0.2 Sq (default: auto).", commands=NO_SWEEP, cli_type=str,
        cli_help={"batch": "Initial gap g0 in mm at the reference point before loading "
                           "(displacement control): positive = apart, negative = interference; "
                           "or 'auto' = 0.2 Sq of each file (default: auto)."})
    load: float | None = param(None, "N/mm", "Normal force per unit length in N/mm (load control; "
                               "default: off, displacement control).", commands=NO_SWEEP)
    mean_pressure: float | None = param(
        None, "MPa", "Nominal mean pressure in MPa (load control): the areal force is pbar x map "
        "area, a section's load pbar x its length (default: off).", commands=NO_SWEEP,
        attr="mean_pressure_MPa", absent="n/a (not given)")
    reference_length: float | None = param(
        None, "mm", "Reference length l of the logarithm in mm (default: 1; under load control "
        "with L >= 4 mm, L).")
    boundary: str = param("free", "", "free (the paper) or periodic (default: free).",
                          choices=("free", "periodic"), attr="boundary")

    def __post_init__(self):
        given = [k for k in LOADING_KEYS if getattr(self, k) is not None
                 and not (k == "g0" and self.g0 == "auto")]
        if self.g0 == "auto" and len(given) == 1:  # load control: g0 is solved
            object.__setattr__(self, "g0", None)
        if len(given) > 1:
            raise ParameterError(f"give only one of {' and '.join(LOADING_FLAGS[k] for k in given)}")
        g0 = self.g0
        if isinstance(g0, float) and not math.isfinite(g0):
            raise ParameterError(f"--g0 = {g0!r} mm is not finite")
        load = self.load
        if load is not None and not (math.isfinite(load) and load >= 0):
            raise ParameterError(f"--load = {load!r} N/mm must be a non-negative force per length")
        mean_p = self.mean_pressure
        if mean_p is not None and not (math.isfinite(mean_p) and mean_p >= 0):
            raise ParameterError(f"--mean-pressure = {mean_p!r} MPa must be a non-negative pressure")
        ref = self.reference_length
        if ref is not None and not (math.isfinite(ref) and ref > 0):
            raise ParameterError(f"--reference-length = {ref!r} mm must be positive")
        _choice(self, "boundary", "loading.boundary = {value!r}: use free or periodic")

    @property
    def control(self) -> str:
        """"load" (load or mean_pressure given) or "displacement"."""
        return "load" if self.load is not None or self.mean_pressure is not None else "displacement"


@dataclass(frozen=True)
class Solver:
    """``[solver]``: backend, tolerance, limits."""

    name: str = param("fast", "", "fast (an exact active-set method) or clarabel (the paper's QP) "
                      "(default: fast).", flag="--solver", choices=("fast", "clarabel"),
                      attr="solver")
    tol: float = param(1e-9, "1", "Gap and penetration tolerance (dimensionless), relative to the "
                       "largest initial interference (default: 1e-9).", attr="solver_tol")
    max_iter: int | None = param(None, "", "Iteration limit per section: fast counts contact-set "
                                 "updates (default: 100), clarabel interior-point iterations "
                                 "(default: 200); with --areal, of the whole map solve: "
                                 "Polonsky-Keer steps plus the polish's set updates and CG "
                                 "steps, each about one FFT product (default: 2000).")
    workers: int | None = param(
        None, "", "Processes for sections (default: 1 for small fast-solver jobs, else the "
        "machine's cores); with --areal, threads of the map's FFT products (default: the "
        "machine's cores; the answer does not depend on it).",
        cli_help={"batch": "Processes of the local pool, or workers of --dask local (default: "
                           "the machine's cores; with --areal one local process whose FFT "
                           "products use every core, N processes share the cores as threads, "
                           "and --dask local starts one single-threaded worker per core)."})
    memory_budget: float = param(
        2048.0, "MiB", "Refuse a request whose solve would need more than this many MiB (the "
        "chosen sections held together, or the whole map with --areal; default: 2048).",
        cli_help={"batch": "Refuse a file whose solve would need more than this many MiB (its "
                           "chosen sections, or its whole map with --areal; default: 2048). "
                           "Each file is checked alone: with --workers N, up to N files are "
                           "solved at once."},
        attr="memory_budget_MiB")

    def __post_init__(self):
        budget = self.memory_budget
        if not (math.isfinite(budget) and budget > 0):
            raise ParameterError(f"--memory-budget = {budget!r} MiB must be a positive, finite "
                                 f"size in MiB, e.g. 8000")
        _choice(self, "name", "solver.name = {value!r}: use fast or clarabel")
        if not (0 < self.tol < 1):
            raise ParameterError(f"--tol = {self.tol!r} must lie in (0, 1)")
        if self.max_iter is not None and self.max_iter < 1:
            raise ParameterError(f"--max-iter (solver.max_iter) = {self.max_iter!r} must be a "
                                 f"positive number of iterations; leave it out for each "
                                 f"backend's default")
        if self.workers is not None and self.workers < 1:
            raise ParameterError(f"--workers = {self.workers} must be at least 1")


@dataclass(frozen=True)
class SurfacePreparation:
    """``[input]``: reading the file, levelling, form removal, filters, invalid points."""

    pixel_size: float | None = param(None, "mm", "Grid spacing in mm, where the file does not "
                                     "say (default: read from the file).")
    height_unit: str | None = param(None, "", "Unit of the heights (m, mm, um, nm), where the file "
                                    "does not say (default: read from the file).")
    level: str = param("plane", "", "plane (default: remove --form), rows (each row's mean, then "
                       "--form), mean or none (instead of --form).",
                       choices=("plane", "mean", "none", "rows"), attr="levelling")
    dataset: str | None = param(None, "", "HDF5/NetCDF variable holding the heights (default: the "
                                "only 2-D one).")
    length_unit: str | None = param(None, "", "Unit of a line scan's x column (m, mm, um, nm), "
                                    "where the file does not say (default: read from the file).")
    # "." or ","; None: detected from the text
    decimal: str | None = param(None, "", "Decimal mark of a text file: '.' or ',' ('0,123' = "
                                "0.123; columns then split by ';', tab or spaces). (default: "
                                "detected; an ambiguous file is refused).", choices=(".", ","))
    channel: str | None = param(None, "", "Channel of a multi-channel file (DI, IBW, NID, .gwy): "
                                "its name or index, as `info` lists them (default: the file's "
                                "default height channel).")
    resample: bool = param(False, "", "Resample a non-uniform line scan onto a uniform grid "
                           "(default: no).", switch="--resample/--no-resample")
    missing: str = param("interpolate", "", "Invalid points: interpolate (linear along x), error, "
                         "drop (default: interpolate).", choices=("interpolate", "error", "drop"),
                         attr="missing_policy")
    max_gap: int = param(5, "points", "Longest run of invalid points that interpolate bridges "
                         "(in points; default: 5).", attr="missing_max_gap_points")
    # form removed from the whole map (roughcli.surface.form)
    form: str = param("plane", "", "Form removed from the whole map: none, plane (default), "
                      "poly:N, cylinder-x, cylinder-y, sphere.")
    # ISO 16610-21/-61 Gaussian cut-offs (roughcli.surface.filters); None: no filter
    lambda_c: float | None = param(None, "mm", "ISO 16610-21 Gaussian cut-off in mm along x: solve "
                                   "the roughness (default: no filter).", attr="lambda_c_mm",
                                   absent="none")
    lambda_s: float | None = param(None, "mm", "Short-wave Gaussian cut-off in mm, applied first "
                                   "(default: none).", attr="lambda_s_mm", absent="none")
    filter_ends: str = param("renormalise", "", "Filter ends: renormalise (ISO 16610-28, default) "
                             "or discard (cut lambda_c off each end).",
                             choices=("renormalise", "discard"))
    # opt-in spike removal: threshold in robust standard deviations; None: off
    despike: float | None = param(None, "1", "Remove spikes beyond SIGMA robust std of their "
                                  "neighbours (default: off); filled like invalid points.",
                                  attr="despike_sigma", absent="off")

    def __post_init__(self):
        _choice(self, "decimal", "input.decimal = {value!r} must be '.' or ','")
        _choice(self, "missing", "--missing {value!r}: use interpolate, error or drop")
        if self.max_gap < 0:
            raise ParameterError(f"--max-gap = {self.max_gap} must be a number of points >= 0")
        _choice(self, "level", "--level {value!r}: use plane, mean, none or rows")
        from roughcli.surface.form import parse_form

        parse_form(self.form)
        _positive_length(self.lambda_c, "--lambda-c")
        _positive_length(self.lambda_s, "--lambda-s")
        lc, ls = self.lambda_c, self.lambda_s
        if lc is not None and ls is not None and not ls < lc:
            raise ParameterError(f"--lambda-s = {ls!r} mm must be shorter than --lambda-c = {lc!r} mm")
        _choice(self, "filter_ends", "input.filter_ends = {value!r}: use renormalise or discard")
        sigma = self.despike
        if sigma is not None and not (math.isfinite(sigma) and sigma > 0):
            raise ParameterError(f"--despike = {sigma!r} must be a positive number of robust "
                                 "standard deviations, e.g. 5")
        _positive_length(self.pixel_size, "--pixel-size")
        from roughcli.surface.heightmap import parse_unit

        if self.height_unit is not None:
            parse_unit(self.height_unit, "--height-unit")
        if self.length_unit is not None:  # refused before reading, even if unused
            parse_unit(self.length_unit, "--length-unit")

    @property
    def filtered(self) -> bool:
        """Whether a Gaussian filter (lambda_c or lambda_s) is on."""
        return self.lambda_c is not None or self.lambda_s is not None


@dataclass(frozen=True)
class Sections:
    """``[sections]``: which rows are solved (at most one of positions, every, all)."""

    positions: tuple | None = param(None, "mm", "y positions in mm, e.g. 0,0.2,0.4 (nearest row; "
                                    "default: the config's, else 5 evenly spaced rows, the paper's "
                                    "choice: y = 0, 1/4, 1/2, 3/4, 1 of the map).",
                                    flag="--sections", cli_type=str)
    every: int | None = param(None, "rows", "Solve every K-th row (in rows; default: off).")
    all: bool = param(False, "", "Solve every row (default: the config's sections, else 5 evenly "
                      "spaced rows).", flag="--all-sections")

    def __post_init__(self):
        # before anything is read or an existing output is refused: no map makes it valid
        if self.every is not None and (isinstance(self.every, bool) or self.every < 1):
            raise SectionError(f"sections.every = {self.every} must be a positive number of rows")


@dataclass(frozen=True)
class Stress:
    """``[stress]``: subsurface stress under each solved section (SPEC Sec. 11)."""

    enabled: bool = param(False, "", "Subsurface stress under each solved section: von Mises and "
                          "shear maxima (default: off).", flag="--stress", switch="--stress/--no-stress",
                          commands=("solve",))
    depth: float | None = param(None, "mm", "Depth of a uniform stress grid in mm (default: a "
                                "graded grid, 1/20 of the narrowest to 3 x the widest contact "
                                "half-width).", flag="--stress-depth", commands=("solve",))
    points: int = param(100, "", "Depth points of the stress grid (default: 100).",
                        flag="--stress-points", commands=("solve",), attr="stress_points")
    friction: float = param(0.0, "1", "Coulomb friction coefficient of full sliding for the stress "
                            "(default: 0).", flag="--friction", commands=("solve",),
                            attr="friction")

    def __post_init__(self):
        if self.depth is not None and not (math.isfinite(self.depth) and self.depth > 0):
            raise ParameterError(f"--stress-depth = {self.depth!r} mm must be a positive depth")
        if self.points < 1:
            raise ParameterError(f"--stress-points = {self.points} must be at least 1")
        if not (math.isfinite(self.friction) and self.friction >= 0):
            raise ParameterError(f"--friction = {self.friction!r} must be a Coulomb "
                                 "coefficient >= 0, e.g. 0.1")


@dataclass(frozen=True)
class Output:
    """``[output]``: what the NetCDF file holds."""

    fields: bool = param(False, "", "Also write x, height, gaps, displacement and pressure along "
                         "each section (default: no).", switch="--fields/--no-fields",
                         commands=NO_SWEEP)
    compress: bool = param(False, "", "gzip-compress the NetCDF variables (default: no).",
                           switch="--compress/--no-compress")


@dataclass(frozen=True)
class Flow:
    """``[flow]``: flow factors of an areal sweep (SPEC Sec. 13, roughcli.lubrication.flow)."""

    factors: bool = param(False, "", "sweep --areal: pressure and shear flow factors phi_x, "
                          "phi_y, phi_s of the solved gap per step and the percolation point "
                          "(default: off).", flag="--flow-factors",
                          switch="--flow-factors/--no-flow-factors", commands=("sweep",))


#: TOML table -> section class (the order of the tables in the TOML and the help)
TABLES = {"body1": RoughBody, "body2": CounterBody, "bodies": BodyPair, "loading": Loading,
          "solver": Solver, "input": SurfacePreparation, "sections": Sections,
          "stress": Stress, "output": Output, "flow": Flow}


@dataclass(frozen=True)
class RunDescription:
    """Every parameter of a run, in the config's units (moduli in Pa, lengths in mm).

    Typed access: ``cfg.body1.hardness``, ``cfg.input.filtered``. ``given`` holds the
    dotted keys set by a config file or a flag (the rules that depend on what the user
    said, e.g. ``--level mean`` with ``--form``); ``extra`` holds keys outside the TOML
    schema that a run carries (a batch's ``sweep.loads``).

    The dotted read ``cfg["body1.hardness"]`` and ``cfg.get(...)`` of the former
    ``RunConfig`` still work, for code not yet ported.
    """

    body1: RoughBody = field(default_factory=RoughBody)
    body2: CounterBody = field(default_factory=CounterBody)
    bodies: BodyPair = field(default_factory=BodyPair)
    loading: Loading = field(default_factory=Loading)
    solver: Solver = field(default_factory=Solver)
    input: SurfacePreparation = field(default_factory=SurfacePreparation)
    sections: Sections = field(default_factory=Sections)
    stress: Stress = field(default_factory=Stress)
    output: Output = field(default_factory=Output)
    flow: Flow = field(default_factory=Flow)
    sources: dict = field(default_factory=dict, compare=False)  # dotted -> default|config|flag
    extra: dict = field(default_factory=dict)

    def __post_init__(self):
        from roughcli.lubrication.conductance import check_conductivities

        check_conductivities(self.body1.conductivity, self.body2.conductivity)
        if self.body1.rigid and self.body2.rigid and self.bodies.contact_modulus is None:
            raise ParameterError("both bodies are rigid (modulus1 = modulus2 = inf): give at least "
                                 "one finite Young's modulus")
        if self.bodies.contact_modulus is not None:
            moduli = [f"--modulus{n}" for n in (1, 2) if self.given(f"body{n}.modulus")]
            if moduli:
                raise ParameterError(f"give either --contact-modulus (E' in MPa) or "
                                     f"{' and '.join(moduli)} (Pa), not both: E' replaces the "
                                     f"moduli")
        level = self.input.level
        if level in ("mean", "none") and self.given("input.form"):
            raise ParameterError(f"--level {level} replaces the form fit, and --form "
                                 f"{self.input.form} was given too: drop one (--level rows or "
                                 "plane keep --form)")

    def given(self, dotted: str) -> bool:
        """Whether a config file or a flag set ``dotted`` (not the built-in default)."""
        return self.sources.get(dotted, "default") != "default"

    @property
    def values(self) -> dict:
        """``{"section.key": value}`` of every key (and the extra ones)."""
        out = {f"{t}.{f.name}": getattr(getattr(self, t), f.name)
               for t in TABLES for f in fields(getattr(self, t))}
        return out | dict(self.extra)

    # --- the former RunConfig's dotted access --------------------------------------
    def __getitem__(self, dotted: str):
        table, _, key = dotted.partition(".")
        if table in TABLES and key in SCHEMA[table]:
            return getattr(getattr(self, table), key)
        return self.extra[dotted]

    def get(self, dotted, default=None):
        try:
            return self[dotted]
        except KeyError:
            return default

    def with_values(self, **dotted_values) -> RunDescription:
        """A copy with ``section__key=value`` replaced (marked as given), validated again."""
        return from_values(self.values | {k.replace("__", "."): v for k, v in dotted_values.items()},
                           self.sources | {k.replace("__", "."): "flag" for k in dotted_values})


def from_values(values: dict, sources: dict | None = None) -> RunDescription:
    """Build (and validate) a description from ``{"section.key": value}``; keys outside
    the schema go to ``extra``. Missing keys take their defaults."""
    tables = {t: {} for t in TABLES}
    extra = {}
    for dotted, v in values.items():
        t, _, k = dotted.partition(".")
        if t in TABLES and k in SCHEMA[t]:
            tables[t][k] = v
        else:
            extra[dotted] = v
    sections = {t: cls(**tables[t]) for t, cls in TABLES.items()}
    return RunDescription(**sections, sources=dict(sources or {}), extra=extra)


def _schema():
    out = {}
    for table, cls in TABLES.items():
        out[table] = {}
        for f in fields(cls):
            typ = {"float": float, "float | None": float, "int | None": int, "int": int,
                   "bool": bool, "str": str, "str | None": str, "tuple | None": list,
                   "float | str | None": object}[f.type]
            default = f.default if f.default is not MISSING else None
            out[table][f.name] = (typ, f.metadata["unit"], default)
    return out


#: table -> key -> (type, unit, default), the TOML schema (generated from the dataclasses)
SCHEMA = _schema()


@dataclass(frozen=True)
class Param:
    """One CLI option / API keyword of the description."""

    name: str  # the keyword: modulus1, lambda_c, all_sections
    flag: str  # --modulus1
    dotted: str  # body1.modulus
    unit: str
    default: Any
    help: str
    commands: tuple
    choices: tuple | None
    switch: str | None
    cli_type: Any  # float, int, bool, str (the option's type; None allowed)
    cli_help: dict
    attr: str | None  # the result attribute that records the value (None: not one-to-one)
    absent: str | None  # that attribute's text for None

    def help_for(self, command: str) -> str:
        return self.cli_help.get(command, self.help)


_BODY_WORDS = {"body1": ("rough body", 1, ""), "body2": ("counter-body", 2, ": a cylinder along y")}


def _params() -> tuple:
    out = []
    for table, cls in TABLES.items():
        for f in fields(cls):
            m = f.metadata
            body, n, flat_y = _BODY_WORDS.get(table, ("", "", ""))
            flag = (m["flag"] or "--" + f.name.replace("_", "-")).format(n=n)
            help_ = m["help"].format(body=body, n=n, flat_y=flat_y)
            typ = SCHEMA[table][f.name][0]
            cli_type = m["cli_type"] or (float if typ is object else typ)
            if m["switch"]:
                cli_type = bool
            out.append(Param(flag.lstrip("-").replace("-", "_"), flag, f"{table}.{f.name}",
                             m["unit"], SCHEMA[table][f.name][2], help_, m["commands"],
                             m["choices"], m["switch"], cli_type, m["cli_help"],
                             m["attr"] and m["attr"].format(n=n), m["absent"]))
    return tuple(out)


#: every option of the description, in table order
PARAMS = _params()


def name_given(message: str, given, label) -> str:
    """``message`` in the words of the caller: the TOML key (``body1.modulus``) of each
    option in ``given`` (its :attr:`Param.name`) and the flag (``--modulus1``) of every
    option replaced by ``label(param)``, the CLI's flag or the API's keyword, so that a
    refusal names what the user typed. An option already named by its label is left
    alone."""
    for p in PARAMS:
        said = label(p)
        if said in message:
            continue
        if p.name in given:
            message = re.sub(rf"(?<![\w.-]){re.escape(p.dotted)}(?![\w])", said, message)
        if said != p.flag:
            message = re.sub(rf"(?<![\w-]){re.escape(p.flag)}(?![\w-])", said, message)
    return message


def cli_params(command: str) -> list[Param]:
    """The description's options that ``command`` takes."""
    return [p for p in PARAMS if command in p.commands]


def replace_section(desc: RunDescription, **tables) -> RunDescription:
    """``desc`` with whole sections replaced (``loading=Loading(load=1.0)``)."""
    return replace(desc, **tables)
