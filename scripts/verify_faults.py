"""Inject each fault that issue 19 lists into a copy of the package and run `verify` on it.

    python scripts/verify_faults.py [ROOT] [FAULT ...]

For every fault: copy ROOT (default: this checkout) to a temporary folder, apply the one
textual patch, run ``python -m roughcontact verify -f json`` there and print one line with
the exit code and the failed checks. A fault that verify does not catch prints
"0 of N failed" and exit 0; tests/test_verify.py (slow) asserts that none does.
The patches are exact strings of the current source: when the code they patch changes,
the script stops with the fault's name instead of silently testing nothing.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

FAULTS = {
    "Love kernel x1.02": [
        ("roughcli/contact/areal.py", "    return val / (math.pi * e_star)\n",
         "    return 1.02 * val / (math.pi * e_star)\n")],
    "free boundary made periodic (no zero padding)": [
        ("roughcli/contact/areal.py", "mx = scipy.fft.next_fast_len(2 * self.nx - 1, real=True)",
         "mx = self.nx"),
        ("roughcli/contact/areal.py", "my = scipy.fft.next_fast_len(2 * self.ny - 1, real=False)",
         "my = self.ny")],
    "areal tolerance loosened 100x": [
        ("roughcli/solvers/areal.py", "DEFAULT_TOL = 1e-9", "DEFAULT_TOL = 1e-7")],
    "areal hardness cap at 1.01 H": [
        ("roughcli/solvers/areal.py", "gap, g0=g0, force=force, hardness=hardness,",
         "gap, g0=g0, force=force, hardness=None if hardness is None else 1.01 * hardness,")],
    "section hardness cap at 1.01 H": [
        ("roughcli/solvers/__init__.py",
         "backend = cls(operator, tol=tol, max_iter=max_iter, hardness=hardness)",
         "backend = cls(operator, tol=tol, max_iter=max_iter, "
         "hardness=None if hardness is None else 1.01 * hardness)")],
    "friction stress sign flipped": [
        ("roughcli/contact/stress.py", "    mu = float(friction)\n", "    mu = -float(friction)\n")],
    "section sweep stiffness x1.01": [
        ("roughcli/solvers/__init__.py",
         "return float(self.operator.pixel_size * response.sum()), response",
         "return 1.01 * float(self.operator.pixel_size * response.sum()), response")],
    "areal sweep stiffness x1.01": [
        ("roughcli/solvers/areal.py",
         "return operator.cell_area * float(x.sum()), q.reshape(operator.shape)",
         "return 1.01 * operator.cell_area * float(x.sum()), q.reshape(operator.shape)"),
        # the PCG path (contact sets over STIFFNESS_DENSE_MAX nodes), which verify's Hertz
        # sphere at 128^2 takes
        ("roughcli/solvers/areal.py",
         "return operator.cell_area * value, q.reshape(operator.shape)",
         "return 1.01 * operator.cell_area * value, q.reshape(operator.shape)")],
}


def run_fault(root: Path, name: str) -> str:
    with tempfile.TemporaryDirectory() as tmp:
        tree = Path(tmp) / "tree"
        shutil.copytree(root / "roughcli", tree / "roughcli",
                        ignore=shutil.ignore_patterns("__pycache__"))
        for rel, old, new in FAULTS[name]:
            path = tree / rel
            text = path.read_text()
            if text.count(old) != 1:
                sys.exit(f"{name}: the patched line is no longer in {rel}; update FAULTS")
            path.write_text(text.replace(old, new))
        run = subprocess.run([sys.executable, "-m", "roughcli", "verify", "-f", "json"],
                             cwd=tree, env=dict(os.environ, PYTHONPATH=str(tree)),
                             capture_output=True, text=True)
    try:
        checks = json.loads(run.stdout)["checks"]
    except (json.JSONDecodeError, KeyError):
        tail = run.stderr.strip().splitlines()[-1:] or ["(no output)"]
        return f"{name}: exit {run.returncode}, no JSON: {tail[0]}"
    failed = [f"{c['case']} | {c['quantity']}" for c in checks if not c["passed"]]
    return f"{name}: exit {run.returncode}, {len(failed)} of {len(checks)} failed; {failed[:2]}"


def main(argv: list[str]) -> None:
    root = Path(argv[0]).resolve() if argv else Path(__file__).resolve().parents[1]
    for name in argv[1:] or list(FAULTS):
        print(run_fault(root, name), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
