"""The package's layering rules, read from the source with ``ast`` (nothing is imported).

* No private name crosses a module boundary: ``from a import _x`` and ``a._x`` are
  refused unless ``_x`` is defined in the importing module itself; a private module
  (``pkg/_mod.py``) is imported only from inside its own package ``pkg``.
* Only ``roughcli/cli/`` imports typer or rich.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "roughcli"
MODULES = sorted(PACKAGE.rglob("*.py"))
UI_LIBRARIES = ("typer", "rich", "click")


def _dotted(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _package_of(path: Path) -> str:
    name = _dotted(path)
    return name if path.name == "__init__.py" else name.rpartition(".")[0]


def _absolute(path: Path, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = _package_of(path).split(".")
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _private_parts(module: str) -> list[str]:
    return [p for p in module.split(".") if p.startswith("_") and not p.startswith("__")]


def violations(path: Path, source: str | None = None) -> list[str]:
    """Every broken rule in the module at ``path`` (its text, or ``source`` if given)."""
    if source is None:
        source = path.read_text(encoding="utf-8")
    tree = ast.parse(source, str(path))
    here = _package_of(path)
    out = []

    def check_module(module: str, lineno: int):
        parts = module.split(".")
        for i, part in enumerate(parts):
            if part.startswith("_") and not part.startswith("__"):
                owner = ".".join(parts[:i])  # the package the private module belongs to
                if not (here == owner or here.startswith(owner + ".")):
                    out.append(f"{path.name}:{lineno}: imports private module {module}")
                break

    imported_modules = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                check_module(alias.name, node.lineno)
                imported_modules[alias.asname or alias.name.split(".")[0]] = alias.name
                if alias.name.split(".")[0] in UI_LIBRARIES and not here.startswith("roughcli.cli"):
                    out.append(f"{path.name}:{node.lineno}: imports {alias.name} outside cli/")
        elif isinstance(node, ast.ImportFrom):
            module = _absolute(path, node)
            if module.split(".")[0] in UI_LIBRARIES and not here.startswith("roughcli.cli"):
                out.append(f"{path.name}:{node.lineno}: imports {module} outside cli/")
            if not module.startswith("roughcli"):
                continue
            check_module(module, node.lineno)
            for alias in node.names:
                name = alias.name
                if name.startswith("_") and not name.startswith("__"):
                    target = f"{module}.{name}"
                    # a private submodule of one's own package is fine (checked above)
                    owner = module
                    if not (here == owner or here.startswith(owner + ".")):
                        out.append(f"{path.name}:{node.lineno}: imports private {target}")
                if module.startswith("roughcli"):
                    imported_modules[alias.asname or name] = f"{module}.{name}"
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                and node.value.id in imported_modules and node.attr.startswith("_")
                and not node.attr.startswith("__")):
            target = imported_modules[node.value.id]
            if target.startswith("roughcli"):
                owner = target
                if not (here == owner or here.startswith(owner + ".")):
                    out.append(f"{path.name}:{node.lineno}: uses private "
                               f"{target}.{node.attr}")
    return out


@pytest.mark.parametrize("path", MODULES, ids=[_dotted(p) or "roughcli" for p in MODULES])
def test_no_private_name_crosses_a_module_and_ui_stays_in_cli(path):
    assert violations(path) == []


def test_the_checker_catches_each_rule():
    """The rules above fire on a module (placed in roughcli/runs/) that breaks each."""
    source = ("import rich\n"
              "from roughcli.solvers._common import CONVERGED\n"
              "from roughcli.io.output import _tmp_name\n"
              "import roughcli.io.output as out\n"
              "x = out._private\n"
              "from roughcli.runs._own import y\n")  # own package's private module: fine
    found = violations(PACKAGE / "runs" / "probe.py", source)
    assert len(found) == 4, found
    assert any("rich outside cli" in f for f in found)
    assert any("private module roughcli.solvers._common" in f for f in found)
    assert any("private roughcli.io.output._tmp_name" in f for f in found)
    assert any("roughcli.io.output._private" in f for f in found)


def test_help_imports_no_numerics():
    """`roughcontact --help` (the CLI's import) loads no numpy, xarray, scipy or h5py: the
    start-up figures in the README depend on it (benchmarks/bench_pipeline.py --startup)."""
    import subprocess
    import sys

    code = ("import sys, roughcli.cli; "
            "print(sorted(m for m in ('numpy', 'xarray', 'scipy', 'h5py', 'matplotlib') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=PACKAGE.parent).stdout.strip()
    assert out == "[]", out


#: The layout's "never": (importing package, imported package) pairs that must not occur
#: (plots read results only; the readers and the surface know no physics; the solvers
#: know neither files nor runs nor the CLI; the contact mechanics is no solver).
NEVER = (
    ("roughcli.plots", "roughcli.runs"),
    ("roughcli.io", "roughcli.contact"), ("roughcli.io", "roughcli.solvers"),
    ("roughcli.surface", "roughcli.contact"), ("roughcli.surface", "roughcli.solvers"),
    ("roughcli.solvers", "roughcli.io"), ("roughcli.solvers", "roughcli.runs"),
    ("roughcli.solvers", "roughcli.cli"),
    ("roughcli.contact", "roughcli.solvers"),
)


def _inside(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


def layer_violations(path: Path, source: str | None = None) -> list[str]:
    """Imports of ``path`` (top level or inside functions) that break :data:`NEVER`."""
    if source is None:
        source = path.read_text(encoding="utf-8")
    here = _dotted(path)
    out = []
    for node in ast.walk(ast.parse(source, str(path))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            module = _absolute(path, node)
            targets = [module] + [f"{module}.{a.name}" for a in node.names]
        else:
            continue
        for low, high in NEVER:
            if _inside(here, low) and any(_inside(t, high) for t in targets):
                out.append(f"{path.name}:{node.lineno}: {low} imports {high}")
                break
    return out


@pytest.mark.parametrize("path", MODULES, ids=[_dotted(p) or "roughcli" for p in MODULES])
def test_no_layer_imports_what_it_must_never(path):
    assert layer_violations(path) == []


@pytest.mark.parametrize("low, high", NEVER)
def test_the_layer_checker_catches_each_never(low, high):
    where = PACKAGE / Path(*low.split(".")[1:]) / "probe.py"
    for source in (f"import {high}.x\n", f"from {high} import y\n",
                   f"def f():\n    from {high}.z import w\n"):
        assert layer_violations(where, source), (low, high, source)
