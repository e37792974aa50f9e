"""roughcontact: elastic contact pressure of rough surfaces, section by section.

Plane-strain elastic half-space, discretised into a linear complementarity problem and
solved as a quadratic programme (Quintana Castillo, Luersen, Profito), with the
corrections of the project's SPEC.
"""

from ._version import __version__
from .config import RunConfig, build_config
from .errors import RoughContactError
from .heightmap import HeightMap
from .kernel import InfluenceOperator, contact_modulus
from .pipeline import prepare, run
from .readers import ReadOptions, read_heightmap
from .solvers import make_solver, solve_contact

__all__ = [
    "__version__",
    "RunConfig",
    "build_config",
    "RoughContactError",
    "HeightMap",
    "InfluenceOperator",
    "contact_modulus",
    "prepare",
    "run",
    "ReadOptions",
    "read_heightmap",
    "make_solver",
    "solve_contact",
]
