"""Make the files in sample_data/ (seeded, so every run gives the same bytes of data).

    python scripts/make_sample_data.py [--out sample_data]

1. ``paper-wavy-{64,256,1024}.csv``: the paper's analytic wavy case (Eq. 3.1) as a single
   profile of heights z = -0.001 cos(50 x) mm on x = linspace(-1, 1, N). A measured
   height enters the gap as r = -(z - z_ref) (SPEC Sec. 5), so with ``--level none`` the
   gap is g0 + x^2/2R + 0.001 cos(50 x), exactly as printed in the paper.
2. ``liner.h5`` and ``polished.h5``: synthetic stand-ins for the paper's two measured
   surfaces (which are not public), 702 x 702 points over 0.8 x 0.8 mm:
   - plateau-honed cylinder liner: a fine random plateau plus cross-hatched honing
     grooves at +-30 deg (rounded V profiles of random depth and width), scaled to
     Sq = 0.45 um; the grooves make the height distribution negatively skewed.
   - surface polished with 1200-grit paper: directional random roughness (long
     correlation along the polishing direction) with a few fine scratches, Sq = 7 nm.
   Heights are stored in um as float32, with attributes dx, dy, length_unit, height_unit.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

N_MAP = 702
SIZE_MM = 0.8
SEED = 20261214


def gaussian_field(rng, n, dx, corr_x, corr_y, hurst=0.8):
    """Random field with a Gaussian-rolloff self-affine spectrum (correlation lengths in mm)."""
    kx = 2 * np.pi * np.fft.fftfreq(n, dx)
    ky = 2 * np.pi * np.fft.fftfreq(n, dx)
    KX, KY = np.meshgrid(kx, ky)
    q2 = (KX * corr_x) ** 2 + (KY * corr_y) ** 2
    spectrum = (1.0 + q2) ** (-(1.0 + hurst) / 2.0)
    noise = rng.standard_normal((n, n)) + 1j * rng.standard_normal((n, n))
    z = np.real(np.fft.ifft2(noise * np.sqrt(spectrum)))
    return (z - z.mean()) / z.std()


def liner(rng):
    dx = SIZE_MM / (N_MAP - 1)
    x = np.arange(N_MAP) * dx
    X, Y = np.meshgrid(x, x)
    plateau = gaussian_field(rng, N_MAP, dx, corr_x=0.003, corr_y=0.003)
    z = 0.25 * plateau
    for angle in (np.deg2rad(30.0), np.deg2rad(-30.0)):
        # distance across grooves running at +-angle to x
        s = -X * np.sin(angle) + Y * np.cos(angle)
        n_grooves = 18
        centres = rng.uniform(s.min(), s.max(), n_grooves)
        for c in centres:
            depth = rng.uniform(0.8, 3.0)
            width = rng.uniform(0.006, 0.02)  # mm
            d = np.abs(s - c) / width
            z -= depth * np.clip(1.0 - d**2, 0.0, None)
    z -= z.mean()
    return z / z.std() * 0.45  # um


def polished(rng):
    dx = SIZE_MM / (N_MAP - 1)
    z = gaussian_field(rng, N_MAP, dx, corr_x=0.01, corr_y=0.002, hurst=0.9)
    x = np.arange(N_MAP) * dx
    X, Y = np.meshgrid(x, x)
    for _ in range(12):  # fine scratches nearly along x
        angle = rng.normal(0.0, np.deg2rad(3.0))
        c = rng.uniform(0, SIZE_MM)
        s = -X * np.sin(angle) + Y * np.cos(angle)
        z -= rng.uniform(1.0, 2.5) * np.exp(-(((s - c) / 0.003) ** 2))
    z -= z.mean()
    return z / z.std() * 0.007  # um


def write_map(path: Path, heights_um, description):
    import h5py

    dx = SIZE_MM / (N_MAP - 1)
    with h5py.File(path, "w") as f:
        ds = f.create_dataset("heights", data=heights_um.astype(np.float32),
                              compression="gzip", compression_opts=6, shuffle=True)
        ds.attrs["dx"] = dx
        ds.attrs["dy"] = dx
        ds.attrs["length_unit"] = "mm"
        ds.attrs["height_unit"] = "um"
        ds.attrs["description"] = description
        f.attrs["generator"] = f"scripts/make_sample_data.py, seed {SEED}"


def write_wavy(path: Path, n: int):
    x = np.linspace(-1.0, 1.0, n)
    z = -0.001 * np.cos(50.0 * x)  # mm
    dx = x[1] - x[0]
    with open(path, "w") as fh:
        fh.write("# The paper's analytic wavy profile, Eq. (3.1): gap term 0.001 cos(50 x), x in mm\n")
        fh.write(f"# heights z = -0.001 cos(50 x) on x = linspace(-1, 1, {n}); solve with --level none\n")
        fh.write(f"# dx = {float(dx)!r} mm\n")
        fh.write("# height_unit = mm\n")
        fh.write(",".join(repr(float(v)) for v in z) + "\n")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "sample_data")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for n in (64, 256, 1024):
        write_wavy(args.out / f"paper-wavy-{n}.csv", n)
    rng = np.random.default_rng(SEED)
    write_map(args.out / "liner.h5", liner(rng),
              "synthetic plateau-honed cylinder liner, Sq 0.45 um, negative skewness")
    write_map(args.out / "polished.h5", polished(rng),
              "synthetic surface polished with 1200-grit paper, Sq 7 nm")
    for p in sorted(args.out.iterdir()):
        print(f"{p.name:24s} {p.stat().st_size / 1e6:7.2f} MB")


if __name__ == "__main__":
    main()
