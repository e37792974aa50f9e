"""What the sweep table costs: the same sweep with its table and with ``-q`` (issue 20).

    python benchmarks/bench_table.py [--repo PATH]

Runs ``roughcontact sweep sample_data/liner.h5 --config configs/paper-liner.toml --every 2
--loads 1:50:log12`` (351 sections x 12 loads = 4212 table rows) twice in a fresh process,
stderr to a file (as in a log: 160 columns), once with the table and once with ``-q``,
and prints the wall time and the CPU time (user + system, the run and its worker
processes) of each. On a shared machine the wall time follows the load; the CPU time is
the work done. ``--repo`` runs another checkout's code (e.g. the main branch, to compare).
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SWEEP = ["sweep", str(REPO / "sample_data" / "liner.h5"), "--config",
         str(REPO / "configs" / "paper-liner.toml"), "--every", "2", "--loads", "1:50:log12"]


def run(repo: Path, extra: list[str]) -> tuple[float, float, int]:
    """(wall s, CPU s of the child and its workers, lines on stderr)."""
    with tempfile.TemporaryDirectory() as folder:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        with open(Path(folder) / "err.txt", "wb") as err:
            subprocess.run([sys.executable, "-m", "roughcli", *SWEEP, *extra, "-o",
                            str(Path(folder) / "s.nc")], cwd=folder, stderr=err,
                           stdout=subprocess.DEVNULL, check=True,
                           env=dict(os.environ, PYTHONPATH=str(repo)))
        wall = time.perf_counter() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        lines = len((Path(folder) / "err.txt").read_text(encoding="utf-8").splitlines())
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repo", type=Path, default=REPO, help="checkout whose code runs")
    args = parser.parse_args()
    results = {}
    for name, extra in (("table", []), ("-q", ["-q"])):
        results[name] = run(args.repo, extra)
        wall, cpu, lines = results[name]
        print(f"{name:6s} wall {wall:6.1f} s  CPU {cpu:6.1f} s  stderr lines {lines}")
    (wt, ct, _), (wq, cq, _) = results["table"], results["-q"]
    print(f"table share: wall {(wt - wq) / wq:+.0%}, CPU {(ct - cq) / cq:+.0%} of the -q run")


if __name__ == "__main__":
    main()
