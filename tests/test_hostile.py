"""Damaged and hostile inputs, odd paths and signals, through the real CLI (issue 16).

Each case builds its input in ``tmp_path`` (a generator per category), runs
``python -m roughcli`` in a child process and checks the promise of the README's
"Errors and exit codes": the exit code, exactly one line on stderr (no traceback), no
file left behind or clobbered, and, for the inflation and giant-size cases, a bound on
the child's peak memory (``resource.getrusage(RUSAGE_CHILDREN).ru_maxrss`` of a fresh
process that runs only that child).

The default run (``make test``) keeps one case of each category: output equal to the
input, a FIFO target, full disk, a FIFO input, the X3P and gzip bombs, a damaged X3P,
overflowing heights, deep TOML, an over-long output name, the giant declared map (both
refusals, through solve), a wide map in bounded tiles (64 rows), tiles covering a map, a
corrupt HDF5 chunk and a dangling link, a decimal-comma profile. Only ``make test-all``
(``-m ""``) runs the variants: symlinked/hard-linked/``..`` outputs, batch output equal to
an input, character-device/folder/socket targets, ``batch --resume`` strings, full disk in
``batch``, a FIFO among batch inputs, ``--dask`` at an HTTP or a silent server (15 s
bound), the other damaged X3P members (deflate, encrypted, Deflate64, negative size),
``info`` on 1e308, empty positions and ``--sections ''``, 200 000 duplicates, over-long
input and config names, the legal 250-character output, the UTF-8 BOM, ``info`` on the
giant map, the 512-row wide map, external links and NetCDF-4 damage, ``input.decimal``
from a config and ';'-separated decimal commas.
"""

from __future__ import annotations

import gzip
import hashlib
import json
import os
import resource
import signal
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO, small_heights_um, write_h5

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX paths and signals")

RUN_TIMEOUT = 120  # s: a bound for a hang, never a speed assertion
slow = pytest.mark.slow  # variants of a category kept out of the default run (make test-all)


# The child's peak memory is measured by a small launcher so that RUSAGE_CHILDREN holds
# only that child (the pytest process has other children).
_LAUNCHER = textwrap.dedent("""
    import json, resource, subprocess, sys
    p = subprocess.run(sys.argv[1:], capture_output=True)
    sys.stdout.write(json.dumps({
        "code": p.returncode, "out": p.stdout.decode(errors="replace"),
        "err": p.stderr.decode(errors="replace"),
        "maxrss_kb": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss}))
""")


class Run:
    def __init__(self, code, out, err, maxrss_kb):
        self.code, self.out, self.err, self.maxrss_mb = code, out, err, maxrss_kb / 1024

    def lines(self):
        return [ln for ln in self.err.splitlines() if ln.strip()]


def roughcontact(*args, cwd, limit_fsize: int | None = None, stdin=None) -> Run:
    """Run ``python -m roughcli args`` from this worktree in ``cwd``; its exit, stderr, peak RSS."""
    env = dict(os.environ, PYTHONPATH=str(REPO), COLUMNS="200", MPLBACKEND="Agg")
    cmd = [sys.executable, "-c", _LAUNCHER, sys.executable, "-m", "roughcli",
           *[str(a) for a in args]]
    preexec = None
    if limit_fsize is not None:
        def preexec():  # "disk full": writes past the limit fail with EFBIG
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
            resource.setrlimit(resource.RLIMIT_FSIZE, (limit_fsize, limit_fsize))
    p = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, timeout=RUN_TIMEOUT,
                       preexec_fn=preexec, stdin=stdin)
    assert p.returncode == 0, p.stderr.decode()
    d = json.loads(p.stdout)
    return Run(d["code"], d["out"], d["err"], d["maxrss_kb"])


def assert_one_line_error(run: Run, *fragments, code: int = 2):
    """Exit ``code``, exactly one stderr line, the error prefix, no traceback."""
    assert run.code == code, run.err
    assert "Traceback" not in run.err, run.err
    lines = run.lines()
    assert len(lines) == 1, run.err
    assert lines[0].startswith("roughcontact: error: "), run.err
    for f in fragments:
        assert f in lines[0], run.err


def digest(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


SOLVE = ["solve", "--sections", "0", "--g0", "auto", "--quiet"]


@pytest.fixture
def small(tmp_path) -> Path:
    return write_h5(tmp_path / "map.h5", {"heights": small_heights_um()})


# --- 1. data loss and device files --------------------------------------------------------


@pytest.mark.parametrize("how", ["same", *(pytest.param(h, marks=slow) for h in ("symlink", "hardlink", "dotdot"))])
def test_output_equal_to_input_is_refused_even_with_overwrite(tmp_path, small, how):
    before = digest(small)
    target = {"same": small, "dotdot": tmp_path / "sub" / ".." / "map.h5"}.get(how)
    if how == "dotdot":
        (tmp_path / "sub").mkdir()
    if how == "symlink":
        target = tmp_path / "link.nc"
        target.symlink_to(small)
    if how == "hardlink":
        target = tmp_path / "hard.nc"
        os.link(small, target)
    names = listing(tmp_path)
    run = roughcontact(*SOLVE, small, "-o", target, "--overwrite", cwd=tmp_path)
    assert_one_line_error(run, "is the input file", "never replaced")
    assert digest(small) == before
    assert listing(tmp_path) == names


@slow
def test_batch_output_equal_to_an_input_is_refused(tmp_path, small):
    before = digest(small)
    run = roughcontact("batch", small, "-o", small, "--overwrite", "--sections", "0",
                       "--g0", "auto", "--quiet", cwd=tmp_path)
    assert_one_line_error(run, "is the input file")
    assert digest(small) == before


@pytest.mark.parametrize("kind", ["fifo", *(pytest.param(k, marks=slow) for k in ("chardev", "folder", "socket"))])
def test_only_regular_files_are_replaced(tmp_path, small, kind):
    if kind == "fifo":
        target = tmp_path / "out.nc"
        os.mkfifo(target)
        word = "FIFO"
    elif kind == "chardev":
        target = Path("/dev/null")
        word = "character device"
    elif kind == "folder":
        target = tmp_path / "out.nc"
        target.mkdir()
        word = "is a folder"
    else:
        import socket

        target = tmp_path / "s.nc"
        sock = socket.socket(socket.AF_UNIX)
        sock.bind(str(target))
        word = "socket"
    st = os.stat(target)
    run = roughcontact(*SOLVE, small, "-o", target, "--overwrite", cwd=tmp_path)
    assert_one_line_error(run, word)
    after = os.stat(target)
    assert (after.st_ino, after.st_mode) == (st.st_ino, st.st_mode)
    assert not any(n.endswith(".part") for n in listing(tmp_path))


def test_atomic_write_never_replaces_a_file_created_meanwhile(tmp_path):
    """The window between the check and the rename: another run wrote the target."""
    from roughcli.errors import OutputError
    from roughcli.io.output import atomic_write, target_state

    target = tmp_path / "out.nc"
    state = target_state(target)  # None: new path

    def write(tmp):
        Path(tmp).write_bytes(b"ours")
        target.write_bytes(b"theirs")  # the other run finishes first

    with pytest.raises(OutputError, match="created or changed by another program"):
        atomic_write(target, write, overwrite=True, expect=state)
    assert target.read_bytes() == b"theirs"
    assert listing(tmp_path) == ["out.nc"]
    # Without a recorded state and without --overwrite: refused as well.
    target.unlink()
    with pytest.raises(OutputError, match="exists: pass --overwrite"):
        atomic_write(target, write)
    assert target.read_bytes() == b"theirs"
    assert listing(tmp_path) == ["out.nc"]


def test_atomic_write_refuses_a_target_replaced_during_resume(tmp_path):
    from roughcli.errors import OutputError
    from roughcli.io.output import atomic_write, target_state

    target = tmp_path / "out.nc"
    target.write_bytes(b"old batch")
    state = target_state(target)

    def write(tmp):
        Path(tmp).write_bytes(b"resumed")
        other = tmp_path / "other"
        other.write_bytes(b"another run's batch")
        os.replace(other, target)

    with pytest.raises(OutputError, match="another program"):
        atomic_write(target, write, overwrite=True, expect=state)
    assert target.read_bytes() == b"another run's batch"


@slow
def test_resume_keeps_strings_intact(tmp_path):
    """Resumed file == fresh run's file in every variable (longer status strings included)."""
    import xarray as xr
    import xarray.testing as xrt

    ok = write_h5(tmp_path / "a.h5", {"heights": small_heights_um()})
    bad = tmp_path / "b.h5"
    bad.write_bytes(b"\x89HDF\r\n\x1a\n" + b"\x00" * 64)  # unreadable: a long file_error
    common = ["--sections", "0", "--g0", "auto", "--quiet", "--workers", "1"]
    # First run with the good file only: its strings are short ('ok', '').
    r1 = roughcontact("batch", ok, "-o", "resumed.nc", *common, cwd=tmp_path)
    assert r1.code == 0, r1.err
    r2 = roughcontact("batch", ok, bad, "-o", "resumed.nc", "--resume", *common, cwd=tmp_path)
    assert r2.code == 0, r2.err
    r3 = roughcontact("batch", ok, bad, "-o", "fresh.nc", *common, cwd=tmp_path)
    assert r3.code == 0, r3.err
    resumed = xr.load_dataset(tmp_path / "resumed.nc", engine="h5netcdf")
    fresh = xr.load_dataset(tmp_path / "fresh.nc", engine="h5netcdf")
    assert str(resumed["file_status"].values[1]) == "error"
    assert str(resumed["file_error"].values[1]) == str(fresh["file_error"].values[1])
    drop = [v for v in fresh.data_vars if v in ("solve_time",)]
    xrt.assert_identical(resumed.drop_vars(drop).reset_coords(drop=False).drop_attrs(),
                         fresh.drop_vars(drop).reset_coords(drop=False).drop_attrs())


# --- 2. hangs and crashes -----------------------------------------------------------------


@pytest.mark.parametrize("command", ["solve", pytest.param("batch", marks=slow)])
def test_full_disk_while_writing(tmp_path, small, command):
    """RLIMIT_FSIZE in the child: writes past 4 kB fail with EFBIG, as on a full disk.

    Before: HDF5 raised in its close and the interpreter died with a segfault (-11)."""
    args = ([*SOLVE, small] if command == "solve"
            else ["batch", small, "--sections", "0", "--g0", "auto", "--quiet", "--workers", "1"])
    run = roughcontact(*args, "-o", "out.nc", cwd=tmp_path, limit_fsize=4000)
    assert_one_line_error(run, "no space left on the device to write 'out.nc'")
    assert listing(tmp_path) == ["map.h5"]


@slow
def test_fifo_among_batch_inputs_is_refused_unopened(tmp_path, small):
    fifo = tmp_path / "pipe.h5"
    os.mkfifo(fifo)  # opening it for reading would block for ever
    run = roughcontact("batch", small, fifo, "-o", "out.nc", "--sections", "0", "--g0", "auto",
                       "--quiet", "--workers", "1", cwd=tmp_path)
    assert run.code == 0, run.err
    assert "Traceback" not in run.err
    import xarray as xr

    ds = xr.load_dataset(tmp_path / "out.nc", engine="h5netcdf")
    assert [str(s) for s in ds["file_status"].values] == ["ok", "error"]
    assert "not a regular file" in str(ds["file_error"].values[1])


def test_fifo_as_solve_input_is_refused(tmp_path):
    fifo = tmp_path / "pipe.h5"
    os.mkfifo(fifo)
    run = roughcontact(*SOLVE, fifo, "-o", "out.nc", cwd=tmp_path)
    assert_one_line_error(run, "not a regular file")


def _server(kind):
    """A local TCP server that accepts and never answers, or answers in HTTP."""
    import socket
    import threading

    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)
    conns = []

    def serve():
        while True:
            try:
                c, _ = srv.accept()
            except OSError:
                return
            conns.append(c)
            if kind == "http":
                try:
                    c.recv(65536)
                    c.sendall(b"HTTP/1.1 200 OK\r\nContent-Length: 5\r\n\r\nhello")
                except OSError:
                    pass

    threading.Thread(target=serve, daemon=True).start()
    return srv, conns


@pytest.mark.parametrize("kind", [
    pytest.param("http", marks=slow), pytest.param("silent", marks=slow)])  # silent: the 15 s bound
def test_dask_server_that_is_not_a_scheduler(tmp_path, small, kind):
    pytest.importorskip("distributed", reason="the dask extra")
    srv, conns = _server(kind)
    try:
        port = srv.getsockname()[1]
        run = roughcontact("batch", small, "-o", "out.nc", "--dask", f"tcp://127.0.0.1:{port}",
                           "--sections", "0", "--g0", "auto", "--quiet", cwd=tmp_path)
    finally:
        srv.close()
        for c in conns:
            c.close()
    word = "not as a Dask scheduler" if kind == "http" else "never replied"
    assert_one_line_error(run, word)
    assert listing(tmp_path) == ["map.h5"]


def test_dask_address_without_a_port_is_named_as_such(tmp_path, small):
    """`--dask bogus` fails at once on the address, not as a scheduler that did not answer
    "within 10 s" (it failed in 0.7 s with that message)."""
    pytest.importorskip("distributed", reason="the dask extra")
    run = roughcontact("batch", small, "-o", "out.nc", "--dask", "bogus", "--sections", "0",
                       "--quiet", cwd=tmp_path)
    assert run.code == 2
    assert run.err == ("roughcontact: error: --dask 'bogus' is not a scheduler address "
                       "(missing port number in address 'bogus'): give tcp://HOST:PORT, "
                       "e.g. tcp://127.0.0.1:8786, or --dask local\n")
    assert listing(tmp_path) == ["map.h5"]


# --- 3. memory: archives checked against declared sizes while inflating -------------------

MEMORY_BOUND_MB = 400  # the CLI with numpy/xarray/h5py loaded takes ~100-150 MB


def _x3p(path: Path, ny=4, nx=16):
    from test_readers_formats import make_x3p

    return make_x3p(path, small_heights_um(ny, nx) * 1e-6)


def _rezip(src: Path, dst: Path, replace: dict, compress=zipfile.ZIP_DEFLATED):
    """Copy X3P ``src`` to ``dst`` with members replaced by ``replace`` (name -> bytes)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", compress) as zout:
        for info in zin.infolist():
            zout.writestr(info.filename, replace.get(info.filename, zin.read(info.filename)))
    return dst


def _patch_headers(path: Path, *, flag=None, method=None):
    """Set the general-purpose flag or the compression method of every member."""
    b = bytearray(path.read_bytes())
    for sig, flag_at, method_at in ((b"PK\x03\x04", 6, 8), (b"PK\x01\x02", 8, 10)):
        i = b.find(sig)
        while i >= 0:
            if flag is not None:
                b[i + flag_at:i + flag_at + 2] = int(flag).to_bytes(2, "little")
            if method is not None:
                b[i + method_at:i + method_at + 2] = int(method).to_bytes(2, "little")
            i = b.find(sig, i + 4)
    path.write_bytes(bytes(b))


def test_x3p_data_bin_bomb_stops_at_declared_size(tmp_path):
    """main.xml declares 4 x 16 doubles (512 bytes); data.bin inflates to 200 MB.

    Before: zf.read inflated all of it (peak RSS ~ 2 x the inflated size)."""
    src = _x3p(tmp_path / "src.x3p")
    bomb = _rezip(src, tmp_path / "bomb.x3p", {"bindata/data.bin": bytes(200 * 2**20)})
    src.unlink()
    run = roughcontact(*SOLVE, bomb, "-o", "out.nc", cwd=tmp_path)
    assert_one_line_error(run, "bindata/data.bin declares", "512 bytes")
    assert run.maxrss_mb < MEMORY_BOUND_MB, run.maxrss_mb
    assert listing(tmp_path) == ["bomb.x3p"]


def test_gzip_text_bomb_is_refused_at_the_cap(tmp_path):
    """300 MiB of text in a ~400 kB .csv.gz: refused at the 256 MiB cap, streaming.

    Before: gzip.open(...).read() then parsing took several GB."""
    line = ("0.1 " * 1000 + "\n").encode()
    path = tmp_path / "bomb.csv.gz"
    with gzip.open(path, "wb", compresslevel=6) as fh:
        fh.write(b"# dx = 1 um\n# height_unit = um\n")
        for _ in range(300 * 2**20 // len(line)):
            fh.write(line)
    run = roughcontact(*SOLVE, path, "-o", "out.nc", cwd=tmp_path)
    assert_one_line_error(run, "inflates to more than 256 MiB of text")
    assert run.maxrss_mb < MEMORY_BOUND_MB, run.maxrss_mb


# --- 4. damaged files and odd paths: one line, exit 2 -------------------------------------


def _x3p_case(tmp_path, case):
    src = _x3p(tmp_path / "src.x3p")
    dst = tmp_path / "bad.x3p"
    if case == "bad-crc":
        _rezip(src, dst, {}, compress=zipfile.ZIP_STORED)
        b = bytearray(dst.read_bytes())
        off = b.find(b"bindata/data.bin") + len("bindata/data.bin") + 10
        b[off] ^= 0xFF  # a byte of the stored data.bin
        dst.write_bytes(bytes(b))
    elif case == "corrupt-deflate":
        _rezip(src, dst, {"bindata/data.bin": os.urandom(4096)})
        b = bytearray(dst.read_bytes())
        off = b.find(b"bindata/data.bin") + len("bindata/data.bin") + 100
        b[off:off + 64] = b"\xff" * 64
        dst.write_bytes(bytes(b))
    elif case == "encrypted":
        _rezip(src, dst, {})
        _patch_headers(dst, flag=1)
    elif case == "deflate64":
        _rezip(src, dst, {})
        _patch_headers(dst, method=9)
    elif case == "negative-size":
        with zipfile.ZipFile(src) as zin:
            xml = zin.read("main.xml").replace(b"<SizeX>16</SizeX>", b"<SizeX>-16</SizeX>")
        _rezip(src, dst, {"main.xml": xml, "main.checksum": b""})
    src.unlink()
    return dst


@pytest.mark.parametrize("case, fragment", [
    ("bad-crc", "damaged"), pytest.param("corrupt-deflate", "damaged", marks=slow),
    pytest.param("encrypted", "encrypted", marks=slow),
    pytest.param("deflate64", "unsupported ZIP compression", marks=slow),
    pytest.param("negative-size", "must be positive", marks=slow)])
def test_damaged_x3p(tmp_path, case, fragment):
    bad = _x3p_case(tmp_path, case)
    run = roughcontact(*SOLVE, bad, "-o", "out.nc", cwd=tmp_path)
    assert_one_line_error(run, fragment)
    assert listing(tmp_path) == ["bad.x3p"]


def _files_for(tmp_path, case):
    """(args, expected fragment) for the parameter/config/number/path cases."""
    hm = write_h5(tmp_path / "map.h5", {"heights": small_heights_um()})
    mm = {"dx": 0.01, "dy": 0.01, "length_unit": "mm", "height_unit": "mm"}
    if case == "heights-1e300":
        write_h5(tmp_path / "big.h5", {"heights": small_heights_um() * 1e300}, attrs=mm)
        return [*SOLVE, tmp_path / "big.h5", "-o", "o.nc"], "squares overflow float64"
    if case == "info-1e308":
        write_h5(tmp_path / "big.h5", {"heights": np.full((4, 8), 1e308)}, attrs=mm)
        return ["info", tmp_path / "big.h5"], "heights up to 1e+308 mm"
    if case == "nested-toml":
        (tmp_path / "c.toml").write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")
        return [*SOLVE, hm, "--config", "c.toml", "-o", "o.nc"], "nested too deeply"
    if case == "empty-positions":
        (tmp_path / "c.toml").write_text("[sections]\npositions = []\n")
        return ["solve", hm, "--config", "c.toml", "-o", "o.nc"], "is an empty list"
    if case == "empty-sections":
        return ["solve", hm, "--sections", "", "-o", "o.nc"], "names no position"
    if case == "million-duplicates":
        # 200 000 positions (too long for one argv string: through the config)
        (tmp_path / "c.toml").write_text("[sections]\npositions = [" + "0, " * 200_000 + "]\n")
        return ["solve", hm, "--config", "c.toml", "-o", "o.nc"], "and 199989 more"
    if case == "input-name-too-long":
        return [*SOLVE, tmp_path / ("m" * 300 + ".h5"), "-o", "o.nc"], "File name too long"
    if case == "output-name-too-long":
        return [*SOLVE, hm, "-o", "o" * 300 + ".nc"], "over the file system's limit"
    if case == "config-name-too-long":
        return [*SOLVE, hm, "--config", "c" * 300 + ".toml", "-o", "o.nc"], "File name too long"
    raise AssertionError(case)


@pytest.mark.parametrize("case", [
    "heights-1e300", "nested-toml", "output-name-too-long",
    *(pytest.param(c, marks=slow) for c in (
        "info-1e308", "empty-positions", "empty-sections", "million-duplicates",
        "input-name-too-long", "config-name-too-long"))])
def test_one_line_refusals(tmp_path, case):
    args, fragment = _files_for(tmp_path, case)
    before = listing(tmp_path)
    run = roughcontact(*args, cwd=tmp_path)
    assert_one_line_error(run, fragment)
    assert len(run.lines()[0]) < 1000  # capped listings
    assert listing(tmp_path) == before


@slow
def test_legal_long_output_name_gets_a_short_temporary_name(tmp_path, small):
    """250 characters is legal, but '.<name>.<8>.part' would not be: the run succeeds."""
    name = "r" * 247 + ".nc"
    run = roughcontact(*SOLVE, small, "-o", name, cwd=tmp_path)
    assert run.code == 0, run.err
    assert (tmp_path / name).is_file()
    assert listing(tmp_path) == sorted(["map.h5", name])


@slow
def test_bom_does_not_hide_the_columns_header(tmp_path):
    path = tmp_path / "scan.csv"
    x = np.arange(64) * 0.01
    body = "\n".join(f"{float(a)!r}, {float(b)!r}" for a, b in zip(x, small_heights_um(1, 64)[0]))
    path.write_bytes(b"\xef\xbb\xbf# columns = x [mm], z [um]\n" + body.encode() + b"\n")
    run = roughcontact(*SOLVE, path, "-o", "o.nc", cwd=tmp_path)
    assert run.code == 0, run.err
    import xarray as xr

    ds = xr.load_dataset(tmp_path / "o.nc", engine="h5netcdf")
    assert ds.sizes["section"] == 1  # one profile, not a two-column matrix


# --- 5. giant declared sizes: bounded blocks, refusals with the size ----------------------


def _declared_h5(path: Path, ny: int, nx: int, seed: int = 3) -> Path:
    """(ny, nx) float32 in 64 x 4096 chunks, fill value 0, data in three chunks only."""
    import h5py

    rng = np.random.default_rng(seed)
    with h5py.File(path, "w") as f:
        ds = f.create_dataset("heights", shape=(ny, nx), dtype="f4", chunks=(min(64, ny), 4096),
                              fillvalue=0)
        ds.attrs.update(dx=0.001, dy=0.001, length_unit="mm", height_unit="um")
        for c0 in (0, 4096, nx - 4096):
            ds[0:min(64, ny), c0:c0 + 4096] = 0.3 * rng.standard_normal((min(64, ny), 4096))
    return path


GIANT = ["--g0", "0.0005", "--reference-length", "1e4", "--quiet"]


def test_giant_declared_map_all_sections_refused_with_the_size(tmp_path):
    """1e6 x 1e6 points in a file of a few MB: --all-sections needs ~61 TiB: refused.

    Before: the levelling pass read 512 full rows (4 GB as float64) and died out of memory."""
    path = _declared_h5(tmp_path / "giant.h5", 10**6, 10**6)
    run = roughcontact("solve", path, "--all-sections", *GIANT, "-o", "o.nc", cwd=tmp_path)
    assert_one_line_error(run, "1000000 sections of 1000000 points need about", "TiB",
                          "--memory-budget")
    assert run.maxrss_mb < MEMORY_BOUND_MB, run.maxrss_mb
    assert listing(tmp_path) == ["giant.h5"]


@pytest.mark.parametrize("command", ["solve", pytest.param("info", marks=slow)])
def test_giant_declared_map_whole_map_pass_refused_with_the_size(tmp_path, command):
    """Five sections fit in memory, but the form fit would read 1e12 points: refused."""
    path = _declared_h5(tmp_path / "giant.h5", 10**6, 10**6)
    args = (["solve", path, "--sections", "0,1,2,3,4", *GIANT, "-o", "o.nc"]
            if command == "solve" else ["info", path])
    run = roughcontact(*args, cwd=tmp_path)
    assert_one_line_error(run, "declares 1000000 x 1000000 = 1e+12 points",
                          "7.28 TiB as float64", "crop the map")
    assert run.maxrss_mb < MEMORY_BOUND_MB, run.maxrss_mb
    assert listing(tmp_path) == ["giant.h5"]


@pytest.mark.parametrize("ny", [64, pytest.param(512, marks=pytest.mark.slow)])
def test_wide_map_solved_within_a_bounded_block(tmp_path, ny):
    """ny x 2^19 points: the form pass reads 4 M-point tiles, not 512 full rows.

    Peak RSS before (512-row blocks as float64) / after, benchmarks/bench_declared.py:
    64 rows 582 / 271 MiB, 512 rows 3219 / 270 MiB."""
    path = _declared_h5(tmp_path / "wide.h5", ny, 2**19)
    run = roughcontact("solve", path, "--sections", "0", *GIANT, "-o", "o.nc", cwd=tmp_path)
    assert run.code == 0, run.err
    assert run.maxrss_mb < MEMORY_BOUND_MB, run.maxrss_mb
    import h5py
    import xarray as xr

    ds = xr.load_dataset(tmp_path / "o.nc", engine="h5netcdf")
    assert ds.sizes["section"] == 1
    # The plane fitted by tiles equals the normal equations of the whole map, summed here
    # in closed form over the grid (x = j dx, y = i dy) and over the non-zero chunks.
    # ny = 512: 2^28 points, over FORM_FULL_POINTS: the form is fitted on 32 rows evenly
    # spaced 0..511 (and section row 0), so the sums run over those rows only
    nx = 2**19
    used = (np.arange(ny) if ny * nx <= 2**26
            else np.unique(np.round(np.linspace(0, ny - 1, 2**24 // nx)).astype(int)))
    with h5py.File(path) as f:
        z = f["heights"][used.tolist(), :].astype(float) * 1e-3  # mm
    ii, jj = np.nonzero(z)
    x, y, zv = jj * 0.001, used[ii] * 0.001, z[ii, jj]
    sx, sxx = np.arange(nx).sum() * 0.001, (np.arange(nx) ** 2).sum() * 1e-6
    sy, syy = used.sum() * 0.001, (used ** 2).sum() * 1e-6
    ny = used.size
    n = ny * nx
    ata = np.array([[n, sx * ny, sy * nx], [sx * ny, sxx * ny, sx * sy],
                    [sy * nx, sx * sy, syy * nx]])
    atz = np.array([zv.sum(), (x * zv).sum(), (y * zv).sum()])
    c, a, b = np.linalg.solve(ata, atz)
    assert float(ds.attrs["levelling_slope_x"]) == pytest.approx(a, rel=1e-6)
    assert float(ds.attrs["levelling_slope_y"]) == pytest.approx(b, rel=1e-6)


@pytest.mark.parametrize("fmt", ["h5", "nc"])
def test_tiles_cover_the_map_once_and_fit_the_same_form(tmp_path, fmt):
    """iter_blocks with a small budget: tiles in both directions, each point once, and the
    form fitted over them equals numpy's least squares on the whole map."""
    import xarray as xr

    from roughcli.io import iter_blocks
    from roughcli.surface.conditioning import fit_map_form

    ny, nx, d = 40, 300, 0.01
    rng = np.random.default_rng(1)
    z_um = rng.standard_normal((ny, nx)) + 0.5 * np.arange(nx) * d + 2.0 * np.arange(ny)[:, None] * d
    z_um[3, 7] = np.nan
    path = tmp_path / f"m.{fmt}"
    if fmt == "h5":
        import h5py

        with h5py.File(path, "w") as f:
            ds = f.create_dataset("heights", data=z_um, chunks=(8, 64))
            ds.attrs.update(dx=d, dy=d, length_unit="mm", height_unit="um")
    else:
        xr.Dataset({"h": (("y", "x"), z_um, {"units": "um"})},
                   coords={"y": ("y", np.arange(ny) * d, {"units": "mm"}),
                           "x": ("x", np.arange(nx) * d, {"units": "mm"})}).to_netcdf(
            path, engine="h5netcdf", encoding={"h": {"chunksizes": (8, 64)}})
    seen = np.zeros((ny, nx), int)
    tiles = list(iter_blocks(path, max_values=1000))
    for rows, c0, z, valid in tiles:
        assert z.size <= 1000 and z.shape == valid.shape
        seen[np.ix_(rows, np.arange(c0, c0 + z.shape[1]))] += 1
        np.testing.assert_array_equal(np.isnan(z), np.isnan(z_um[np.ix_(rows, range(c0, c0 + z.shape[1]))]))
    assert (seen == 1).all()
    assert len({c0 for _, c0, _, _ in tiles}) > 1  # cut along x as well
    form = fit_map_form(iter(tiles), (ny, nx), d, d, "plane", "plane")
    yy, xx = np.nonzero(np.isfinite(z_um))
    a = np.column_stack([np.ones(yy.size), xx * d, yy * d])
    coef = np.linalg.lstsq(a, z_um[yy, xx] * 1e-3, rcond=None)[0]
    assert form.parameters["slope_x"] == pytest.approx(coef[1], rel=1e-10)
    assert form.parameters["slope_y"] == pytest.approx(coef[2], rel=1e-10)
    assert form.parameters["offset"] == pytest.approx(coef[0], rel=1e-10)
    with pytest.raises(Exception, match="--level rows needs whole rows"):
        fit_map_form(iter(tiles), (ny, nx), d, d, "rows", "plane")


# --- 6. damaged HDF5 / NetCDF-4: corrupt chunks, dangling and external links ---------------


def _corrupt_chunk(path: Path, dataset: str, index: int = 5) -> None:
    """Overwrite 30 bytes inside the ``index``-th stored chunk of ``dataset``."""
    import h5py

    with h5py.File(path, "r") as f:
        info = f[dataset].id.get_chunk_info(index)
    b = bytearray(path.read_bytes())
    b[info.byte_offset + 10:info.byte_offset + 40] = b"\xff" * 30
    path.write_bytes(bytes(b))


def _hdf5_damage(tmp_path, case):
    import h5py
    import xarray as xr

    z = small_heights_um(64, 256)
    attrs = {"dx": 0.01, "dy": 0.01, "length_unit": "mm", "height_unit": "um"}
    if case in ("h5-corrupt-chunk", "h5-dangling-link", "h5-external-link"):
        path = tmp_path / "bad.h5"
        with h5py.File(path, "w") as f:
            if case == "h5-corrupt-chunk":
                ds = f.create_dataset("heights", data=z, chunks=(16, 64), compression="gzip")
                ds.attrs.update(attrs)
            elif case == "h5-dangling-link":
                f["heights"] = h5py.SoftLink("/nowhere")
            else:
                f["heights"] = h5py.ExternalLink("notes.txt", "/heights")
        if case == "h5-corrupt-chunk":
            _corrupt_chunk(path, "heights")
        return path
    path = tmp_path / "bad.nc"
    coords = {"y": ("y", np.arange(64) * 0.01, {"units": "mm"}),
              "x": ("x", np.arange(256) * 0.01, {"units": "mm"})}
    xr.Dataset({"h": (("y", "x"), z, {"units": "um"})}, coords=coords).to_netcdf(
        path, engine="h5netcdf", encoding={"h": {"chunksizes": (16, 64), "zlib": True}})
    if case == "nc-corrupt-chunk":
        _corrupt_chunk(path, "h")
    else:
        with h5py.File(path, "a") as f:
            f["h2"] = (h5py.SoftLink("/gone") if case == "nc-dangling-link"
                       else h5py.ExternalLink("notes.txt", "/h"))
    return path


@pytest.mark.parametrize("case, extra, fragment", [
    ("h5-corrupt-chunk", [], "is damaged: HDF5 cannot read its data"),
    ("h5-dangling-link", ["--dataset", "heights"], "is a soft link to '/nowhere', which does not exist"),
    pytest.param("h5-external-link", ["--dataset", "heights"],
                 "external link to '/heights' in 'notes.txt'", marks=slow),
    pytest.param("nc-corrupt-chunk", [], "'h' in 'bad.nc' is damaged: its data cannot be read",
                 marks=slow),
    pytest.param("nc-dangling-link", [], "cannot open 'bad.nc' as NetCDF", marks=slow),
    pytest.param("nc-external-link", [], "cannot open 'bad.nc' as NetCDF", marks=slow),
])
def test_damaged_hdf5_and_netcdf4(tmp_path, case, extra, fragment):
    (tmp_path / "notes.txt").write_text("not an HDF5 file\n")
    bad = _hdf5_damage(tmp_path, case)
    before = listing(tmp_path)
    run = roughcontact(*SOLVE, bad, *extra, "-o", "out.nc", cwd=tmp_path)
    assert_one_line_error(run, fragment)
    assert listing(tmp_path) == before


# --- 7. decimal commas ----------------------------------------------------------------------


def _comma_profile(tmp_path, z_um) -> Path:
    path = tmp_path / "profile.csv"
    body = "\n".join(f"{v:.6f}".replace(".", ",") for v in z_um)
    path.write_text("# dx = 10 um\n# height_unit = um\n" + body + "\n")
    return path


def test_decimal_comma_profile_is_refused_as_ambiguous(tmp_path):
    """'0,123' per line: one column of decimal commas or two of integers; before: read as
    a two-column matrix (two sections of the wrong numbers)."""
    path = _comma_profile(tmp_path, np.abs(small_heights_um(1, 64)[0]))
    run = roughcontact(*SOLVE, path, "-o", "o.nc", cwd=tmp_path)
    assert_one_line_error(run, "either one number with a decimal comma or two columns",
                          "--decimal ,")
    assert listing(tmp_path) == ["profile.csv"]


@pytest.mark.parametrize("how", ["flag", pytest.param("config", marks=slow)])
def test_decimal_comma_profile_read_with_decimal_comma(tmp_path, how):
    import xarray as xr

    z = np.abs(small_heights_um(1, 64)[0])
    path = _comma_profile(tmp_path, z)
    if how == "flag":
        extra = ["--decimal", ","]
    else:
        (tmp_path / "c.toml").write_text('[input]\ndecimal = ","\n')
        extra = ["--config", "c.toml"]
    run = roughcontact(*SOLVE, path, *extra, "--fields", "-o", "o.nc", cwd=tmp_path)
    assert run.code == 0, run.err
    ds = xr.load_dataset(tmp_path / "o.nc", engine="h5netcdf")
    assert ds.sizes["section"] == 1 and ds.sizes["x"] == 64  # one profile of 64 points
    # the plane-levelled heights: z (rounded to 6 decimals as written) minus its LSQ line
    zr = np.round(z, 6) * 1e-3
    x = np.arange(64) * 0.01
    fit = np.polyval(np.polyfit(x, zr, 1), x)
    np.testing.assert_allclose(ds["height"].values[0], zr - fit, atol=1e-12)


@slow
def test_semicolon_cells_with_decimal_commas_are_detected(tmp_path):
    """'0,123;0,456' is unambiguous: read as decimal commas without a flag."""
    z = small_heights_um(3, 16)
    path = tmp_path / "m.csv"
    body = "\n".join(";".join(f"{v:.6f}".replace(".", ",") for v in row) for row in z)
    path.write_text("# dx = 10 um\n# height_unit = um\n" + body + "\n")
    run = roughcontact("info", path, "--format", "json", cwd=tmp_path)
    assert run.code == 0, run.err
    info = json.loads(run.out)
    assert info["shape"] == [3, 16]
    assert info["surfaces"]["raw"]["sq_mm"] == pytest.approx(
        np.std(np.round(z, 6)) * 1e-3, rel=1e-9)


# --- issue 20: bounded text parse, absurd pixel sizes, the form sample of a huge map -------

_READ_PEAK = textwrap.dedent("""
    import resource, sys
    from roughcli.io import read_heightmap
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    hm = read_heightmap(sys.argv[1])
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(hm.heights.shape[0], hm.heights.shape[1], (peak - base) / 1024)
""")


def test_gzip_text_is_parsed_in_bounded_blocks(tmp_path):
    """4 M heights as 16 MB of text in a ~30 kB .csv.gz: the parse adds about the float64
    map (32 MiB) to the peak, not Python lists of floats (~16 x the text).

    Before (whole text, a list of float lists) / after, ``python
    benchmarks/bench_gzip_text.py --lines 4000`` (and ``--repo`` the old checkout): +253 /
    +52 MiB; ``--lines 50000`` (the issue's 200 MB text): read peak 3147 / 488 MiB (the map
    itself is 381 MiB), and ``solve --sections 0`` of it 3192 / 595 MiB."""
    line = ("0.1 " * 1000 + "\n").encode()
    path = tmp_path / "big.csv.gz"
    with gzip.open(path, "wb", compresslevel=6) as fh:
        fh.write(b"# dx = 1 um\n# height_unit = um\n")
        for _ in range(4000):
            fh.write(line)
    p = subprocess.run([sys.executable, "-c", _READ_PEAK, str(path)], cwd=REPO,
                       capture_output=True, text=True, timeout=RUN_TIMEOUT,
                       env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert p.returncode == 0, p.stderr
    ny, nx, added_mb = p.stdout.split()
    assert (int(ny), int(nx)) == (4000, 1000)
    assert float(added_mb) < 80, added_mb  # the map is 30.5 MiB


def test_absurd_pixel_size_is_one_line(tmp_path):
    p = tmp_path / "m.csv"
    p.write_text("0 1 0 1 0 1 0 1\n1 0 1 0 1 0 1 0\n")
    run = roughcontact("solve", p, "--height-unit", "um", "--pixel-size", "1e306", "--load",
                       "1", "-q", "-o", "o.nc", cwd=tmp_path)
    assert_one_line_error(run)
    assert run.lines() == [
        "roughcontact: error: pixel size dx = 1e+306 mm makes the map 8e+306 mm long (8 "
        "points): no surface measurement spans more than 1e+06 mm; check --pixel-size or the "
        "file's length unit"]
    assert listing(tmp_path) == ["m.csv"]


def test_huge_declared_map_fits_its_form_on_a_row_sample(tmp_path, monkeypatch):
    """A map over FORM_FULL_POINTS is fitted on evenly spread whole rows plus the sections
    (the 2048 x 1e6 map of the issue streamed 2e9 points for 515 s); the output says so.

    Small declared-size trick: the thresholds are lowered so a 256 x 4096 map counts as
    huge (2^21 points > 2^16), sampled to 2^15 points = 4 rows, plus section row 3."""
    import h5py
    import xarray as xr
    from typer.testing import CliRunner

    import roughcli.surface.form as form
    from roughcli.cli import app

    monkeypatch.setattr(form, "FORM_FULL_POINTS", 2**16)
    monkeypatch.setattr(form, "FORM_SAMPLE_POINTS", 2**15)
    path = _declared_h5(tmp_path / "huge.h5", 256, 8192)
    with h5py.File(path, "a") as f:  # a tilt the sampled rows must see, plus the rough chunk
        ii = np.arange(256)[:, None]
        f["heights"][:] = f["heights"][:] + (0.02 * ii + 0.001 * np.arange(8192)[None, :])
    out = tmp_path / "o.nc"
    r = CliRunner().invoke(app, ["solve", str(path), "--sections", "0.003", *GIANT,
                                 "-o", str(out)])
    assert r.exit_code == 0, r.output
    note = ("5 of 256 rows (evenly spaced, with the sections): the map's 2.1e+06 points "
            "exceed 6.55e+04")
    assert f"roughcontact: warning: 'huge.h5': the form was fitted on {note}" in r.output
    ds = xr.load_dataset(out, engine="h5netcdf")
    assert ds.attrs["form_rule"] == f"--form, fitted to {note}"
    rows = np.array([0, 3, 85, 170, 255])  # 0..255 in 3 equal steps, and the section
    with h5py.File(path) as f:  # the plane of those rows, least squares by numpy
        z = f["heights"][rows, :].astype(float) * 1e-3  # um -> mm
    jj, ii = np.meshgrid(np.arange(8192), rows)
    a = np.column_stack([np.ones(z.size), jj.ravel() * 0.001, ii.ravel() * 0.001])
    c, sx, sy = np.linalg.lstsq(a, z.ravel(), rcond=None)[0]
    assert float(ds.attrs["levelling_slope_x"]) == pytest.approx(sx, rel=1e-9)
    assert float(ds.attrs["levelling_slope_y"]) == pytest.approx(sy, rel=1e-9)


def test_stress_fields_count_in_the_memory_budget(tmp_path):
    """--stress --fields keeps 4 stress fields x 100 depths per section point until the
    write: 702 liner sections peaked at 3.2 GB under the default 2 GiB budget (reviewer)."""
    liner = REPO / "sample_data" / "liner.h5"
    run = roughcontact("solve", liner, "--all-sections", "--stress", "--fields", "-o", "o.nc",
                       cwd=tmp_path)
    # 296 MiB fixed + 702 x 702 x (64 + 100 + 80 x 100) B = 4132 MiB; (2048 - 296) MiB fit
    # 320 such sections
    assert_one_line_error(run)
    assert run.lines() == [
        "roughcontact: error: 'liner.h5': 702 sections of 702 points with stress fields on "
        "100 depths need about 4.04 GiB of memory, over the memory budget of 2 GiB: choose "
        "at most 320 sections (--sections, --every), fewer depth points (--stress-points), "
        "no --fields, or raise --memory-budget (MiB)"]
    run = roughcontact("solve", liner, "--sections", "0.1", "--memory-budget", "100", "-o",
                       "o.nc", cwd=tmp_path)
    assert run.lines() == [
        "roughcontact: error: 'liner.h5': 1 section of 702 points needs about 296 MiB of "
        "memory, over the memory budget of 100 MiB: raise --memory-budget to at least 297 "
        "(MiB)"]
    assert listing(tmp_path) == []


@pytest.mark.parametrize("every, sections, depths", [(5, 141, 100), (20, 36, 300)])
def test_the_stress_fields_estimate_against_the_measured_peak(tmp_path, every, sections,
                                                              depths):
    from roughcli.runs.pipeline import sections_memory

    liner = REPO / "sample_data" / "liner.h5"
    run = roughcontact("solve", liner, "--every", every, "--stress", "--fields",
                       "--stress-points", depths, "--memory-budget", "10000", "-q", "-o",
                       "o.nc", cwd=tmp_path)
    assert run.code == 0, run.err
    estimate = sections_memory(sections, 702, fields=True, stress_points=depths)
    # an upper bound, not far above: measured 770 MiB against 1067, and 839 against 877
    # (the second reviewer's case, over the estimate at 64 B per depth)
    assert run.maxrss_mb <= estimate <= 1.45 * run.maxrss_mb, (run.maxrss_mb, estimate)
