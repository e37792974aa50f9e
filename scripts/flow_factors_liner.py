"""The README's flow-factor example: the liner sample's areal sweep 1-200 MPa with flow
factors, against Patir and Cheng's isotropic fit, with the plane or a cylinder removed.

    PYTHONPATH=. python scripts/flow_factors_liner.py [--out out]

Runs the same as, for each form F in (plane, cylinder-x):

    roughcontact sweep sample_data/liner.h5 --areal --mean-pressures 1:200:log12 \\
        --flow-factors --form F -o out/liner.flow.F.nc

and prints one markdown table per form (h/sigma, contact fraction, phi_x, phi_y, phi_s,
Patir-Cheng's 1 - 0.9 exp(-0.56 h/sigma) and phi_x - PC, phi_y - PC) and the percolation
point.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

from roughcli.config import build_config  # noqa: E402
from roughcli.io.output import write_netcdf  # noqa: E402
from roughcli.lubrication.flow import patir_cheng  # noqa: E402
from roughcli.runs.areal_sweep import run_areal_sweep  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="out")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(exist_ok=True)
    pressures = np.geomspace(1.0, 200.0, 12)
    for form in ("plane", "cylinder-x"):
        ds = run_areal_sweep("sample_data/liner.h5",
                             build_config(None, flow__factors=True, input__form=form),
                             mean_pressures=pressures)
        write_netcdf(ds, out / f"liner.flow.{form}.nc", overwrite=True)
        t = ds["flow_h_over_sigma"].values
        pc = patir_cheng(t)
        print(f"\n--form {form}: sigma = Sq = {float(ds['flow_sigma']) * 1e3:.4f} um\n")
        print("| pbar [MPa] | contact | h/sigma | phi_x | phi_y | phi_s | Patir-Cheng | "
              "phi_x - PC | phi_y - PC |")
        print("|---|---|---|---|---|---|---|---|---|")
        for j in range(ds.sizes["step"]):
            print(f"| {float(ds['mean_pressure'][j]):.3g} | "
                  f"{float(ds['contact_fraction'][j]):.4f} | {t[j]:.3f} | "
                  f"{float(ds['flow_factor_x'][j]):.4f} | {float(ds['flow_factor_y'][j]):.4f} | "
                  f"{float(ds['shear_flow_factor'][j]):.4f} | {pc[j]:.4f} | "
                  f"{float(ds['flow_factor_x'][j]) - pc[j]:+.4f} | "
                  f"{float(ds['flow_factor_y'][j]) - pc[j]:+.4f} |")
        k = int(ds["percolation_step"])
        print("\npercolation: " + (f"step {k}, contact fraction "
                                   f"{float(ds['percolation_contact_fraction']):.4f}"
                                   if k >= 0 else "the flow never stops (up to 200 MPa)"))


if __name__ == "__main__":
    main()
