"""Peak memory of reading a gzip-compressed text matrix (issue 20).

Writes ``--lines`` lines of 1000 heights (``0.1 `` repeated: 4 kB of text a line) into a
.csv.gz, then reads it with ``roughcli.io.read_heightmap`` in a child process and prints
the child's peak RSS (``resource.getrusage(RUSAGE_SELF)`` in the child) and how much the
read added to it.

    python benchmarks/bench_gzip_text.py --lines 50000              # the issue's 200 MB text
    python benchmarks/bench_gzip_text.py --lines 4000               # tests/test_hostile.py's
    python benchmarks/bench_gzip_text.py --lines 4000 --repo /work/main   # another checkout
"""

from __future__ import annotations

import argparse
import gzip
import os
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

CHILD = textwrap.dedent("""
    import resource, sys, time
    from roughcli.io import read_heightmap
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t = time.perf_counter()
    hm = read_heightmap(sys.argv[1])
    wall = time.perf_counter() - t
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(f"{hm.heights.shape[0]} x {hm.heights.shape[1]} read in {wall:.1f} s: peak RSS "
          f"{peak / 1024:.0f} MiB, {(peak - base) / 1024:.0f} MiB added by the read "
          f"(the float64 map is {hm.heights.nbytes / 2**20:.0f} MiB)")
""")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lines", type=int, default=50_000)
    ap.add_argument("--repo", type=Path, default=REPO, help="the roughcli source to run")
    args = ap.parse_args(argv)
    line = ("0.1 " * 1000 + "\n").encode()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "text.csv.gz"
        with gzip.open(path, "wb", compresslevel=6) as fh:
            fh.write(b"# dx = 1 um\n# height_unit = um\n")
            for _ in range(args.lines):
                fh.write(line)
        print(f"{args.lines * len(line) / 1e6:.0f} MB of text, {path.stat().st_size / 1e3:.0f} "
              f"kB compressed; {args.repo}")
        p = subprocess.run([sys.executable, "-c", CHILD, str(path)], cwd=args.repo,
                           capture_output=True, text=True,
                           env=dict(os.environ, PYTHONPATH=str(args.repo)))
        print(p.stdout.strip() or p.stderr.strip()[-2000:])
    return 0


if __name__ == "__main__":
    sys.exit(main())
