"""Inject each fault issue 19 lists into a copy of the tree and count verify's failures."""
import json, shutil, subprocess, sys, os
SRC = sys.argv[1]
FAULTS = {
 "love x1.02": [("roughcli/contact/areal.py", "    return val / (math.pi * e_star)\n", "    return 1.02 * val / (math.pi * e_star)\n")],
 "free made periodic": [("roughcli/contact/areal.py", "mx = scipy.fft.next_fast_len(2 * self.nx - 1, real=True)", "mx = self.nx"),
                         ("roughcli/contact/areal.py", "my = scipy.fft.next_fast_len(2 * self.ny - 1, real=False)", "my = self.ny")],
 "areal tol x100": [("roughcli/solvers/areal.py", "DEFAULT_TOL = 1e-9", "DEFAULT_TOL = 1e-7")],
 "cap 1.01 H (areal)": [("roughcli/solvers/areal.py", "gap, g0=g0, force=force, hardness=hardness,", "gap, g0=g0, force=force, hardness=None if hardness is None else 1.01 * hardness,")],
 "cap 1.01 H (sections)": [("roughcli/solvers/__init__.py", "backend = cls(operator, tol=tol, max_iter=max_iter, hardness=hardness)", "backend = cls(operator, tol=tol, max_iter=max_iter, hardness=None if hardness is None else 1.01 * hardness)")],
 "friction sign": [("roughcli/contact/stress.py", "    mu = float(friction)\n", "    mu = -float(friction)\n")],
 "section stiffness x1.01": [("roughcli/solvers/__init__.py", "return float(self.operator.pixel_size * response.sum()), response", "return 1.01 * float(self.operator.pixel_size * response.sum()), response")],
 "areal stiffness x1.01": [("roughcli/solvers/areal.py", "return operator.cell_area * float(x.sum()), q.reshape(operator.shape)", "return 1.01 * operator.cell_area * float(x.sum()), q.reshape(operator.shape)")],
}
only = sys.argv[2:] or list(FAULTS)
for name in only:
    dst = f"/work/faults/tree"
    shutil.rmtree(dst, ignore_errors=True)
    shutil.copytree(SRC, dst, ignore=shutil.ignore_patterns(".git", ".venv", "out", "__pycache__"))
    for f, old, new in FAULTS[name]:
        p = os.path.join(dst, f); s = open(p).read()
        assert s.count(old) == 1, (name, f, old)
        open(p, "w").write(s.replace(old, new))
    r = subprocess.run([sys.executable, "-m", "roughcli", "verify", "-f", "json"], cwd=dst,
                       env=dict(os.environ, PYTHONPATH=dst), capture_output=True, text=True)
    try:
        d = json.loads(r.stdout)
        failed = [f"{c['case']} | {c['quantity']}" for c in d["checks"] if not c["passed"]]
        print(f"{name}: exit {r.returncode}, {len(failed)} of {len(d['checks'])} failed; e.g. {failed[:2]}")
    except Exception:
        print(f"{name}: exit {r.returncode}, no json: {r.stderr.strip().splitlines()[-1:]}")
