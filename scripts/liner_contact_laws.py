"""The README's contact-law and conductance example on the liner sample (issue 21, item 6).

Four areal sweeps of ``sample_data/liner.h5`` over 12 mean pressures log-spaced from 1 to
200 MPa, steel on steel, k1 = k2 = 50 W/(m K), written to ``out/``:

1. ``liner.laws.nc``: the sample as it is (``--form plane``).
2. ``liner_bore.removed.nc``: the sample with a bore form added, a circle of radius
   45 mm (a 90 mm bore) across the rows, removed again with ``--form cylinder-x``.
3. ``liner_bore.kept.nc``: the same map with ``--form plane`` only, so the bore stays.
4. ``liner.cylinder.nc``: the sample as it is with ``--form cylinder-x``: what the
   cylinder model removes from the sample itself (compare with 2).

The synthetic sample has no bore form of its own (it is a flat plateau-honed patch, see
``scripts/make_sample_data.py``), so the script adds one (``out/liner_bore.h5``) to show
what removing it changes. Each sweep is the same as the command

    roughcontact sweep out/liner_bore.h5 --areal --mean-pressures 1:200:log12 \\
        --form cylinder-x --conductivity1 50 --conductivity2 50 -o out/liner_bore.removed.nc

and ``roughcontact summary FILE --contact-law`` prints its fits again. The script prints
the Markdown tables of the README. Run from the repository root:
``python scripts/liner_contact_laws.py`` (4 sweeps of 3 to 4.5 min each on this 2-core
machine at load average 12 to 16).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
BORE_RADIUS_MM = 45.0
STEPS = np.geomspace(1.0, 200.0, 12)  # MPa, = --mean-pressures 1:200:log12


def bore_map(out: Path) -> Path:
    """The sample plus the inside of a bore of radius 45 mm, curving up across the rows."""
    import h5py

    from roughcli.io import read_heightmap

    hm = read_heightmap(ROOT / "sample_data" / "liner.h5")
    y = (np.arange(hm.ny) - (hm.ny - 1) / 2.0) * hm.dy
    bore = BORE_RADIUS_MM - np.sqrt(BORE_RADIUS_MM**2 - y**2)  # mm, exact circle
    z = hm.heights + bore[:, None]
    path = out / "liner_bore.h5"
    with h5py.File(path, "w") as f:
        d = f.create_dataset("heights", data=z)
        d.attrs.update({"dx": hm.dx, "dy": hm.dy, "length_unit": "mm", "height_unit": "mm"})
    return path


def sweep(path: Path, form: str, out: Path):
    from roughcli.config import build_config
    from roughcli.io.output import write_netcdf
    from roughcli.runs.areal_sweep import run_areal_sweep

    cfg = build_config(None, input__form=form, body1__conductivity=50.0,
                       body2__conductivity=50.0)
    t = time.perf_counter()
    ds = run_areal_sweep(path, cfg, mean_pressures=STEPS,
                         command_line=f"scripts/liner_contact_laws.py: {path.name} --form {form}")
    write_netcdf(ds, out, overwrite=True)
    return ds, time.perf_counter() - t


def main() -> int:
    out = ROOT / "out"
    out.mkdir(exist_ok=True)
    bore = bore_map(out)
    cases = [("sample as is, --form plane", ROOT / "sample_data" / "liner.h5", "plane",
              out / "liner.laws.nc"),
             ("bore added, removed (--form cylinder-x)", bore, "cylinder-x",
              out / "liner_bore.removed.nc"),
             ("bore added, kept (--form plane)", bore, "plane", out / "liner_bore.kept.nc"),
             ("sample as is, --form cylinder-x", ROOT / "sample_data" / "liner.h5",
              "cylinder-x", out / "liner.cylinder.nc")]
    results = []
    for label, path, form, nc in cases:
        ds, seconds = sweep(path, form, nc)
        results.append((label, ds, seconds, nc))
        print(f"{label}: {seconds:.1f} s -> {nc.relative_to(ROOT)}", file=sys.stderr)
    print("| case | sigma [um] | h/sigma fitted | GT K (resid.) | A [MPa] | Omega | z "
          "(resid.) | power fit p_c at h/sigma = 1.0 / 1.3 [MPa] | edge share at 200 MPa | "
          "C at 1 / 200 MPa [W/K] |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for label, ds, _, _ in results:
        f = {k: float(ds[k]) for k in ("sigma", "gt_k", "gt_residual", "power_a",
                                        "power_omega", "power_z", "power_residual",
                                        "law_h_over_sigma_min", "law_h_over_sigma_max")}
        c = ds["conductance"].values
        at = [f["power_a"] * max(f["power_omega"] - t, 0.0) ** f["power_z"] for t in (1.0, 1.3)]
        print(f"| {label} | {f['sigma'] * 1e3:.3f} | {f['law_h_over_sigma_min']:.3f} to "
              f"{f['law_h_over_sigma_max']:.3f} | {f['gt_k']:.4g} ({f['gt_residual']:.2f}) | "
              f"{f['power_a']:.4g} | {f['power_omega']:.4g} | {f['power_z']:.3g} "
              f"({f['power_residual']:.3f}) | {at[0]:.4g} / {at[1]:.3g} | "
              f"{float(ds['edge_load_share'].values[-1]):.2f} | "
              f"{c[0]:.3g} / {c[-1]:.3g} |")
    print()
    label, ds, _, _ = results[0]
    print(f"Per step, {label} (`roughcontact summary out/liner.laws.nc --contact-law -f csv`):")
    print()
    print("| pbar [MPa] | h/sigma | h [um] | contact [%] | K [N/mm] | C [W/K] |")
    print("|---|---|---|---|---|---|")
    for j in range(ds.sizes["step"]):
        print(f"| {float(ds['asperity_pressure'][j]):.4g} | {float(ds['h_over_sigma'][j]):.3f} "
              f"| {float(ds['mean_gap'][j]) * 1e3:.4f} | "
              f"{float(ds['contact_fraction'][j]) * 100:.3f} | "
              f"{float(ds['stiffness'][j]):.4g} | {float(ds['conductance'][j]):.4g} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
