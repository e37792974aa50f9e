"""Build and write numpy-backed xarray datasets without importing dask.array.

xarray asks "is this a dask array?" of every array it wraps (``Variable.__init__`` ->
``as_compatible_data``, also inside its NetCDF encoders) through
``xarray.namedarray.pycompat.array_type("dask")``, which imports ``dask.array`` the first
time whenever dask is installed (the ``dask`` extra installs it): about 0.25 s of CPU, a
tenth of the map command (``benchmarks/bench_startup.py``, the phase "first xarray
Variable").

A dask array cannot exist unless ``dask.array`` has been imported, so the question can be
answered without the import: :func:`no_dask_import` makes the answer, for as long as the
block runs, a type whose ``isinstance`` check looks ``dask.array.Array`` up in
``sys.modules`` (False while dask.array is not imported; the real check once it is, so a
dask array from another thread is still recognised). Nothing else of xarray changes; the
block restores xarray's cache on leaving it (a later check imports dask.array as before),
and it does nothing when dask.array is already imported or xarray's cache is not where
this xarray version keeps it (then dask is imported as before: slower, never wrong).
``tests/test_startup.py`` checks both halves: the map command imports no dask.array, and
dask-backed data inside and after the block still works.
"""

from __future__ import annotations

import contextlib
import sys

__all__ = ["no_dask_import"]


class _LazyDaskArrayMeta(type):
    """``isinstance(x, T)`` is ``isinstance(x, dask.array.Array)`` if dask.array is loaded."""

    def __instancecheck__(cls, obj) -> bool:
        module = sys.modules.get("dask.array")
        return module is not None and isinstance(obj, module.Array)

    def __subclasscheck__(cls, sub) -> bool:
        module = sys.modules.get("dask.array")
        return module is not None and issubclass(sub, module.Array)


class LazyDaskArray(metaclass=_LazyDaskArrayMeta):
    """Stands for ``dask.array.Array`` in xarray's duck-array check (never instantiated)."""


def _entry_class(module_class):
    class LazyDaskModule(module_class):
        """xarray's record of the dask module, its array type answered lazily and its
        module and version (which xarray does not read for dask) imported on request."""

        type = (LazyDaskArray,)
        available = True

        def __init__(self):  # DuckArrayModule's __init__ is what imports dask.array
            pass

        @property
        def module(self):
            import dask

            return dask

        @property
        def version(self):
            from packaging.version import Version  # xarray's own dependency

            return Version(self.module.__version__)

    return LazyDaskModule


@contextlib.contextmanager
def no_dask_import():
    """While the block runs, xarray's dask-array check does not import dask.array."""
    if "dask.array" in sys.modules:  # nothing to save: xarray's own check is cheap now
        yield
        return
    import importlib.util

    from xarray.namedarray import pycompat

    cache = getattr(pycompat, "_cached_duck_array_modules", None)
    module_class = getattr(pycompat, "DuckArrayModule", None)
    if (not isinstance(cache, dict) or not isinstance(module_class, type) or "dask" in cache
            or importlib.util.find_spec("dask") is None):
        # another xarray layout, already answered, or no dask (then the check is cheap)
        yield
        return
    entry = _entry_class(module_class)()
    cache["dask"] = entry
    try:
        yield
    finally:
        if cache.get("dask") is entry:
            del cache["dask"]
