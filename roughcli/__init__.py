"""roughcontact: elastic contact pressure of rough surfaces, section by section.

Plane-strain elastic half-space, discretised into a linear complementarity problem and
solved as a quadratic programme (Quintana Castillo, Luersen, Profito), with the
corrections of the project's SPEC (docs/SPEC.md).

The names below are imported on first use, so that ``import roughcli.cli`` can set up the
process (BLAS threads) before numpy loads.
"""

from importlib import import_module

from roughcli._version import __version__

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
    "solve_map",
    "solve_areal",
    "sweep_map",
    "solve_profile",
    "RunDescription",
    "build_from_options",
]

_WHERE = {
    "RunConfig": ".config",
    "build_config": ".config",
    "RoughContactError": ".errors",
    "HeightMap": ".surface.heightmap",
    "InfluenceOperator": ".contact.kernel",
    "contact_modulus": ".contact.kernel",
    "prepare": ".runs.pipeline",
    "run": ".runs.pipeline",
    "ReadOptions": ".io",
    "read_heightmap": ".io",
    "make_solver": ".solvers",
    "solve_contact": ".solvers",
    "solve_map": ".api",
    "solve_profile": ".api",
    "solve_areal": ".api",
    "sweep_map": ".api",
    "RunDescription": ".description",
    "build_from_options": ".config",
}


def __getattr__(name):
    if name in _WHERE:
        value = getattr(import_module(_WHERE[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'roughcli' has no attribute {name!r}")
