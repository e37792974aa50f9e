"""The numbers behind tests/test_flow_factors.py's bands, printed for the README.

    PYTHONPATH=. python scripts/flow_factor_checks.py

1. Patir-Cheng sanity band: rigid truncation g = max(z - d, 0) of the test's isotropic
   Gaussian maps (96 x 96, correlation length 4 px, seeds 0 and 1, phi_x and phi_y
   averaged) at h/sigma = 1, 2, 3 against 1 - 0.9 exp(-0.56 h/sigma).
2. Percolation of the solved elastic contact: the test's four self-affine maps (128 x 128,
   Hurst 0.8, periodic), per seed and direction the contact fraction of the first
   bisected load that closes the flow, and their mean (Dapp et al. 2012: 0.424).
Uses the test module's own map makers and bisection, so the numbers are the test's.
"""

from __future__ import annotations

import os
import sys

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
sys.path.insert(0, "tests")

import numpy as np  # noqa: E402
from test_flow_factors import (  # noqa: E402
    _gaussian_map,
    _percolation_thresholds,
    _truncated,
)

from roughcli.lubrication.flow import (  # noqa: E402
    flow_factors,
    patir_cheng,
)


def main():
    print("| h/sigma | phi (mean of phi_x, phi_y, 2 maps) | Patir-Cheng | difference |")
    print("|---|---|---|---|")
    for t in (1.0, 2.0, 3.0):
        phis = []
        for seed in range(2):
            ff = flow_factors(_truncated(_gaussian_map(96, seed, 4.0, 4.0), t), 1.0, 1.0, 1.0)
            phis += [ff.phi_x, ff.phi_y]
        pc = float(patir_cheng(t))
        print(f"| {t:g} | {np.mean(phis):.4f} | {pc:.4f} | {np.mean(phis) - pc:+.4f} |")
    thresholds = _percolation_thresholds(lambda seed, direction, closed: print(
        f"seed {seed}, flow along {direction}: stops at contact fraction {closed:.4f}",
        flush=True))
    print(f"mean {np.mean(thresholds):.4f} (std {np.std(thresholds, ddof=1):.4f})")


if __name__ == "__main__":
    main()
