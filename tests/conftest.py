"""Shared fixtures: small synthetic height maps built in ``tmp_path`` and a CLI runner.

The maps are small (a few rows of 32 to 64 points over well under 4 mm) so that a solve
takes milliseconds; every file states its pixel size and height unit unless a test wants
them missing.
"""

from __future__ import annotations

import os

# One BLAS thread per test process, as the CLI runs (roughcli/cli/__init__.py): OpenBLAS
# threads spin-waiting on a busy machine made one 128^2 flow-factor solve 0.3-0.5 s
# instead of 0.06 s. Before numpy loads; only where the user set nothing.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import hashlib  # noqa: E402
import zipfile  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SAMPLE_DATA = REPO / "sample_data"
CONFIGS = REPO / "configs"

#: Steel on steel, E = 210 GPa, nu = 0.3 (SPEC Sec. 1): E' = E / (1 - nu^2) [MPa], written
#: out here rather than taken from roughcli.contact.kernel.contact_modulus.
STEEL_E_PRIME = 2.0 / (2 * (1 - 0.3**2) / 210e9) / 1e6

#: SPEC Sec. 7, the "reproduced" column of the paper's Table 2:
#: N -> (force [N/mm], max pressure [MPa], contact half-extent [mm]).
SPEC_TABLE2 = {64: (856.7, 2939.0, 0.3333), 256: (851.2, 3991.0, 0.3333),
               1024: (851.1, 4036.0, 0.3314)}

#: Every solver backend; both are core, neither may be skipped.
SOLVERS = ["clarabel", "fast"]

# A small rough map: 8 rows x 48 columns, dx = dy = 0.01 mm (L = 0.48 mm < 4 l), heights
# in um with an RMS of about 0.3 um. Seeded, so every test sees the same numbers.
SMALL_NY, SMALL_NX, SMALL_DX_MM = 8, 48, 0.01


def small_heights_um(ny: int = SMALL_NY, nx: int = SMALL_NX, seed: int = 7) -> np.ndarray:
    """Heights [um] of a smooth random map (sum of a few cosines plus a little noise)."""
    rng = np.random.default_rng(seed)
    x = np.arange(nx) * SMALL_DX_MM
    y = np.arange(ny) * SMALL_DX_MM
    X, Y = np.meshgrid(x, y)
    z = 0.3 * np.cos(2 * np.pi * X / 0.12 + 1.0) + 0.2 * np.cos(2 * np.pi * (X + Y) / 0.07)
    return z + 0.05 * rng.standard_normal((ny, nx))


def rough_map_um(ny: int = 16, nx: int = 128, sq_um: float = 0.45, seed: int = 1) -> np.ndarray:
    """Heights [um] of a random map with a smooth spectrum and RMS ``sq_um``."""
    rng = np.random.default_rng(seed)
    z = rng.standard_normal((ny, nx))
    k = np.fft.rfftfreq(nx)
    spec = 1.0 / (1.0 + (k / 0.05) ** 2)
    z = np.fft.irfft(np.fft.rfft(z, axis=1) * spec, n=nx, axis=1)
    z -= z.mean()
    return z / z.std() * sq_um


def write_csv(path: Path, z, *, dx: str | None = "10 um", dy: str | None = None,
              height_unit: str | None = "um", delimiter: str = ",",
              header: list[str] | None = None) -> Path:
    """A text matrix with ``# key = value unit`` header lines (None leaves a key out).

    ``dx``/``dy`` are strings with their unit (``"10 um"``); a 1-D ``z`` is one row.
    ``header``: these ``key = value unit`` lines instead of dx, dy and height_unit.
    """
    lines = []
    if header is not None:
        lines.extend(f"# {line}" for line in header)
    elif dx is not None:
        lines.append(f"# dx = {dx}")
    if header is None and dy is not None:
        lines.append(f"# dy = {dy}")
    if header is None and height_unit is not None:
        lines.append(f"# height_unit = {height_unit}")
    for row in np.atleast_2d(np.asarray(z, dtype=float)):
        lines.append(delimiter.join(repr(float(v)) for v in row))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def write_h5(path: Path, datasets, *, attrs: dict | None = None, dx: float = SMALL_DX_MM,
             dy: float | None = None, chunks=None) -> Path:
    """An HDF5 file with ``datasets`` (name -> array, or one array stored as ``heights``).

    ``attrs`` go on every 2-D dataset; by default ``dx``, ``dy`` [mm] (``dy`` defaults to
    ``dx``), ``length_unit = "mm"`` and ``height_unit = "um"``. ``chunks`` is passed to
    h5py for every 2-D dataset.
    """
    import h5py

    if not isinstance(datasets, dict):
        datasets = {"heights": datasets}
    default = {"dx": dx, "dy": dx if dy is None else dy, "length_unit": "mm",
               "height_unit": "um"}
    attrs = default if attrs is None else attrs
    with h5py.File(path, "w") as f:
        for name, data in datasets.items():
            data = np.asarray(data)
            ds = f.create_dataset(name, data=data, chunks=chunks if data.ndim == 2 else None)
            if np.ndim(data) == 2:
                for k, v in attrs.items():
                    ds.attrs[k] = v
    return path


X3P_NS = "http://www.opengps.eu/2008/ISO5436_2"


def make_x3p(path: Path, raw, *, dtype="D", dx=1e-6, dy=2e-6, z_inc=1.0, z_off=0.0,
             feature="SUR", valid=None, inline=False, folder="", bad_md5=False,
             prefix="p", x_off=0.0, main_checksum=True, valid_in="record3",
             root="ISO5436_2") -> Path:
    """Write an ISO 5436-2 file; ``raw`` (ny, nx) are the stored values (metres for F/D).

    ``valid`` (bool array) writes bindata/valid.bin; ``inline`` writes <Datum> elements
    (NaN -> empty Datum); ``folder`` puts everything in a sub-folder; ``prefix`` is the
    namespace prefix (None: default namespace); ``valid_in`` puts ValidPointsLink in
    ``"datalink"`` (Record3/DataLink, where ISO 5436-2's schema has it) or ``"record3"``;
    ``root`` is the root element's name (x3ptools writes ``ISO5436``).
    """
    raw = np.atleast_2d(np.asarray(raw))
    ny, nx = raw.shape
    np_dtype = {"I": "<i2", "L": "<i4", "F": "<f4", "D": "<f8"}[dtype]
    data = raw.astype(np_dtype).tobytes()  # C order of (ny, nx): x fastest
    md5 = hashlib.md5(data).hexdigest()
    if bad_md5:
        md5 = "0" * 32
    t = (lambda name: f"{prefix}:{name}") if prefix else (lambda name: name)
    root_open = (f'<{t(root)} xmlns:{prefix}="{X3P_NS}">' if prefix
                 else f'<{root} xmlns="{X3P_NS}">')
    cy = (f"<CY><AxisType>I</AxisType><DataType>D</DataType><Increment>{dy!r}</Increment>"
          f"<Offset>0</Offset></CY>")
    z_inc_xml = f"<Increment>{z_inc!r}</Increment>" if z_inc is not None else ""
    if inline:
        items = "".join("<Datum/>" if not np.isfinite(v) else f"<Datum>{float(v)!r}</Datum>"
                        for v in raw.ravel())
        rec3_data = f"<DataList>{items}</DataList>"
    else:
        vxml = ""
        if valid is not None:
            vbytes = np.packbits(np.asarray(valid, dtype=bool).ravel(), bitorder="little").tobytes()
            vxml = (f"<ValidPointsLink>bindata/valid.bin</ValidPointsLink>"
                    f"<MD5ChecksumValidPoints>{hashlib.md5(vbytes).hexdigest()}"
                    f"</MD5ChecksumValidPoints>")
        inner = vxml if valid_in == "datalink" else ""
        rec3_data = (f"<DataLink><PointDataLink>bindata/data.bin</PointDataLink>"
                     f"<MD5ChecksumPointData>{md5}</MD5ChecksumPointData>{inner}</DataLink>")
        if valid_in != "datalink":
            rec3_data += vxml
    xml = (
        f'<?xml version="1.0" encoding="UTF-8"?>{root_open}'
        f"<Record1><Revision>ISO5436 - 2000</Revision><FeatureType>{feature}</FeatureType>"
        f"<Axes><CX><AxisType>I</AxisType><DataType>D</DataType><Increment>{dx!r}</Increment>"
        f"<Offset>{x_off!r}</Offset></CX>{cy if feature == 'SUR' else ''}"
        f"<CZ><AxisType>A</AxisType><DataType>{dtype}</DataType>{z_inc_xml}"
        f"<Offset>{z_off!r}</Offset></CZ></Axes></Record1>"
        f"<Record2><Date>2024-01-01T00:00:00+00:00</Date><Instrument><Manufacturer>Acme"
        f"</Manufacturer><Model>WLI-1</Model><Serial>1</Serial><Version>1</Version>"
        f"</Instrument></Record2>"
        f"<Record3><MatrixDimension><SizeX>{nx}</SizeX><SizeY>{ny}</SizeY><SizeZ>1</SizeZ>"
        f"</MatrixDimension>{rec3_data}</Record3>"
        f"<Record4><ChecksumFile>main.checksum</ChecksumFile></Record4>"
        f"</{t(root) if prefix else root}>"
    ).encode()
    base = f"{folder}/" if folder else ""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr(base + "main.xml", xml)
        if main_checksum:
            zf.writestr(base + "main.checksum", f"{hashlib.md5(xml).hexdigest()} *main.xml\n")
        if not inline:
            zf.writestr(base + "bindata/data.bin", data)
            if valid is not None:
                zf.writestr(base + "bindata/valid.bin", vbytes)
    return path


@pytest.fixture
def small_map_csv(tmp_path) -> Path:
    """8 x 48 map, dx = 10 um given in the header, heights in um."""
    return write_csv(tmp_path / "small.csv", small_heights_um())


@pytest.fixture
def small_map_h5(tmp_path) -> Path:
    """8 x 48 map in ``heights``, dx = dy = 0.01 mm, heights in um."""
    return write_h5(tmp_path / "small.h5", {"heights": small_heights_um()})


@pytest.fixture
def runner():
    from typer.testing import CliRunner

    return CliRunner()


@pytest.fixture(autouse=True)
def _no_inherited_columns(monkeypatch):
    """No COLUMNS from the test runner: pytest-xdist's workers export COLUMNS=80, which
    the CLI honours as the width asked for (a pipe's COLUMNS is); a test that wants a
    width passes it (``cli(..., env={"COLUMNS": "70"})``)."""
    monkeypatch.delenv("COLUMNS", raising=False)


class Cli:
    """``cli(args)`` runs ``roughcontact <args>`` in process, in ``tmp_path``."""

    def __init__(self, runner, folder: Path):
        from roughcli.cli import app

        self.app = app
        self.runner = runner
        self.folder = folder

    def __call__(self, *args, **kwargs):
        return self.runner.invoke(self.app, [str(a) for a in args], **kwargs)

    def ok(self, *args, **kwargs):
        """As calling it, and assert exit 0 (the message is the command's stderr)."""
        result = self(*args, **kwargs)
        assert result.exit_code == 0, stderr_of(result)
        return result

    def new_files(self, before: set) -> set:
        """Files that appeared in the folder since ``before`` (a set of names)."""
        return {p.name for p in self.folder.iterdir()} - before


@pytest.fixture
def cli(runner, tmp_path, monkeypatch) -> Cli:
    """In-process CLI in ``tmp_path`` (the default output ``<stem>.contact.nc`` lands there)."""
    monkeypatch.chdir(tmp_path)
    return Cli(runner, tmp_path)


def invoke(*args, **kwargs):
    """``roughcontact ARGS`` in process (Typer's CliRunner); each argument str()-ed.

    The one way the tests run the CLI in process (the ``cli`` fixture adds a working
    folder); subprocess runs of the installed script live in the tests that need them.
    """
    from typer.testing import CliRunner

    from roughcli.cli import app

    return CliRunner().invoke(app, [str(a) for a in args], **kwargs)


def solve_to(args, out: Path, *extra) -> Path:
    """``roughcontact solve ARGS -o OUT -q --overwrite EXTRA``; asserts exit 0; OUT."""
    result = invoke("solve", *args, "-o", out, "-q", "--overwrite", *extra)
    assert result.exit_code == 0, stderr_of(result)
    return Path(out)


def solve(args, folder: Path, name: str = "out.nc", *extra):
    """:func:`solve_to` into ``folder / name``, the result loaded (file closed)."""
    import xarray as xr

    return xr.load_dataset(solve_to(args, Path(folder) / name, *extra), engine="h5netcdf")


def stderr_of(result) -> str:
    """The stderr of a CliRunner result (Click >= 8.2 keeps it apart; older mixes it)."""
    try:
        return result.stderr
    except ValueError:  # Click < 8.2 with mix_stderr=True
        return result.output


def unwrap(text: str) -> str:
    """Undo rich's line wrapping (a space turned into a newline) inside ``text``."""
    import re

    return re.sub(r" ?\n(?!$)", " ", text)


def rough_profile(n, length, rms, hurst=0.8, seed=0):
    """Self-affine profile: Gaussian noise filtered to a power spectrum k^-(1+2H)."""
    rng = np.random.default_rng(seed)
    k = np.fft.rfftfreq(n, d=length / n)
    amp = np.zeros_like(k)
    amp[1:] = k[1:] ** (-(1 + 2 * hurst) / 2)
    z = np.fft.irfft(np.fft.rfft(rng.standard_normal(n)) * amp, n=n)
    z -= z.mean()
    return z * (rms / z.std())


def rough_section(n=702, seed=0, radius=500.0, length=0.8, rms=0.45e-3):
    """(operator, gap shape [mm], g0 [mm]) of a rough section in the paper's liner setting
    (SPEC Sec. 8: 0.8 mm, R = 500 mm, only the peaks touch; elastic peaks 1.5-2.7 GPa for
    seeds 0-2)."""
    from roughcli.contact.kernel import InfluenceOperator

    h = length / (n - 1)
    x = (np.arange(n) - (n - 1) / 2) * h
    gap = x**2 / (2 * radius) - rough_profile(n, length, rms, seed=seed)
    return InfluenceOperator(n, h, STEEL_E_PRIME), gap, 0.2 * rms


def noise_maps(folder: Path, shapes, seed: int) -> list[Path]:
    """HDF5 maps ``map0.h5, map1.h5, ...`` of seeded white noise (Sq 0.45 um as the liner
    sample, float32), dx = dy = 2 um: the batch tests' inputs, one per (ny, nx) of ``shapes``."""
    import h5py

    paths = []
    for i, (ny, nx) in enumerate(shapes):
        z = np.random.default_rng(seed + i).normal(0.0, 0.45, (ny, nx)).astype("float32")
        path = folder / f"map{i}.h5"
        with h5py.File(path, "w") as f:
            d = f.create_dataset("heights", data=z)
            d.attrs.update(dx=0.002, dy=0.002, length_unit="mm", height_unit="um")
        paths.append(path)
    return paths


def interrupt_after_first_file(monkeypatch, module, name: str):
    """Make ``module.name`` (a batch runner taking ``on_file_done``) raise KeyboardInterrupt
    right after its first file is done, as Ctrl-C there would (the resume tests); returns
    the real runner, to put back before the resume."""
    real = getattr(module, name)

    def interrupted(paths, cfg, *, on_file_done=None, **kwargs):
        def hook(i, n, rec):
            on_file_done(i, n, rec)
            if i == 1:
                raise KeyboardInterrupt

        return real(paths, cfg, on_file_done=hook, **kwargs)

    monkeypatch.setattr(module, name, interrupted)
    return real


def raise_once(real, exc_type, calls: list):
    """``real`` wrapped so that its first call raises ``exc_type()`` (a signal injected at
    that point) and later calls run it; every call is appended to ``calls``."""
    def wrapper(*args, **kwargs):
        calls.append(1)
        if len(calls) == 1:
            raise exc_type()
        return real(*args, **kwargs)

    return wrapper
