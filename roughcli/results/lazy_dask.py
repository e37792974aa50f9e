"""Build and write numpy-backed xarray datasets without importing dask.array or dask.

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
The same holds for xarray's ``is_dask_collection`` (which imports dask's top level, 0.2 s
more): while the block runs it answers False unless ``dask.base`` is loaded.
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
    """While the block runs, xarray's dask checks import neither dask.array nor dask."""
    with contextlib.ExitStack() as stack:
        if "dask.array" not in sys.modules:  # else xarray's own check is cheap now
            stack.enter_context(_lazy_array_type())
        if "dask" not in sys.modules:
            stack.enter_context(_lazy_collection_check())
        yield


def _lazy_dask_collection(x) -> bool:
    """``dask.base.is_dask_collection(x)`` if dask is loaded, else False (no dask graph
    can exist before dask.base is imported: every dask collection module imports it)."""
    base = sys.modules.get("dask.base")
    return base is not None and bool(base.is_dask_collection(x))


@contextlib.contextmanager
def _lazy_collection_check():
    """xarray's ``is_dask_collection`` (asked of the data of every index coordinate and of
    every text variable it encodes) answered by :func:`_lazy_dask_collection`: the real
    one imports dask's top level when dask is installed, 0.2 s of CPU."""
    import importlib.util

    from xarray.namedarray import utils

    original = getattr(utils, "is_dask_collection", None)
    if not callable(original) or importlib.util.find_spec("dask") is None:
        yield  # another xarray layout, or no dask (then the check is cheap)
        return
    utils.is_dask_collection = _lazy_dask_collection
    try:
        yield
    finally:
        if utils.is_dask_collection is _lazy_dask_collection:
            utils.is_dask_collection = original


@contextlib.contextmanager
def _lazy_array_type():
    """xarray's cached record of the dask module with its array type answered lazily."""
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
