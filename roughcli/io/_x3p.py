"""ISO 5436-2 (X3P) height maps and profiles, read natively (zipfile, xml.etree, numpy).

An X3P file is a ZIP archive holding ``main.xml`` (the description; found at the root or
in a sub-folder) and, usually, ``bindata/data.bin`` (the heights) with an optional
``bindata/valid.bin`` (validity bit mask). What is read, and how:

- Element names are matched by their local name, whatever the namespace prefix. The root
  is ``ISO5436_2`` (the standard) or ``ISO5436`` (x3ptools writes it; same schema).
- ``Record1/FeatureType``: ``SUR`` (areal map, rows = y) or ``PRF`` (a single profile).
- ``Record1/Axes/CX`` and ``CY``: ``AxisType`` must be ``I`` (incremental); ``Increment``
  is the spacing and ``Offset`` the position of the first point, both in metres (the
  standard's unit), converted to mm.
- ``Record1/Axes/CZ``: ``DataType`` ``I`` (int16), ``L`` (int32), ``F`` (float32) or
  ``D`` (float64). Integers are scaled, z = Offset + raw * Increment [m]; floats are
  heights in metres (plus ``Offset`` if given). Heights are converted to mm.
- ``Record3/MatrixDimension``: SizeX, SizeY (SizeZ must be 1).
- ``Record3/DataLink/PointDataLink``: the binary file, little-endian, x fastest, then y.
  ``MD5ChecksumPointData`` is checked; a mismatch is a :class:`X3PChecksumWarning`.
- ``Record3/DataLink/ValidPointsLink`` (optional; where the ISO 5436-2 schema puts it,
  also accepted directly in ``Record3``): one bit per point in the same order, least
  significant bit first, 1 = valid; its ``MD5ChecksumValidPoints`` (next to it) is
  checked too. Invalid points are NaN and ``valid`` is False there.
- ``Record3/DataList/Datum`` (instead of a DataLink): one height per element, in data
  order; an empty ``<Datum/>`` is an invalid point.
- Float heights that are NaN are invalid as well.
- ``main.checksum`` (optional, the MD5 of main.xml) is checked.

Units are always stated by the file (metres), so ``--pixel-size`` and ``--height-unit``
are only checked against it (a conflict is an error).

References
----------
ISO 5436-2:2012, Geometrical product specifications (GPS) -- Surface texture: Profile
method; Measurement standards -- Part 2: Software measurement standards.
OpenGPS X3P format description, https://www.opengps.eu
"""

from __future__ import annotations

import hashlib
import posixpath
import warnings
import xml.etree.ElementTree as ET
import zipfile
import zlib
from dataclasses import dataclass

import numpy as np

from roughcli.errors import InputFormatError, MetadataError
from roughcli.io.base import Reader
from roughcli.io.magic import ZIP_MAGIC
from roughcli.io.metadata import resolve_height_unit, resolve_spacing
from roughcli.surface.heightmap import HeightMap

__all__ = ["read", "X3PChecksumWarning", "DATA_TYPES", "ROOT_NAMES", "X3pLayout", "X3pPoints"]


class X3PChecksumWarning(UserWarning):
    """An MD5 checksum stored in an X3P file does not match its content."""


DATA_TYPES = {"I": np.dtype("<i2"), "L": np.dtype("<i4"), "F": np.dtype("<f4"),
              "D": np.dtype("<f8")}

M_TO_MM = 1e3

#: Root element names accepted: ISO 5436-2's ``ISO5436_2`` and x3ptools' ``ISO5436``.
ROOT_NAMES = ("ISO5436_2", "ISO5436")


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1].split(":")[-1]


def _child(elem, name):
    if elem is None:
        return None
    for c in elem:
        if _local(c.tag) == name:
            return c
    return None


def _path(elem, *names):
    for n in names:
        elem = _child(elem, n)
        if elem is None:
            return None
    return elem


def _text(elem, *names):
    e = _path(elem, *names)
    if e is None or e.text is None:
        return None
    t = e.text.strip()
    return t or None


def _float(elem, names, name, default=None):
    t = _text(elem, *names)
    if t is None:
        return default
    try:
        return float(t)
    except ValueError:
        raise InputFormatError(f"{'/'.join(names)} = {t!r} in {name!r} is not a number") from None


def _find_main(zf, name):
    candidates = [n for n in zf.namelist() if posixpath.basename(n).lower() == "main.xml"]
    if not candidates:
        raise InputFormatError(f"{name!r} is a ZIP archive without main.xml: not an X3P file")
    return min(candidates, key=lambda n: (n.count("/"), n))


def _member(zf, link, main_name, name):
    """The archive member a DataLink names: as given, next to main.xml, or by basename."""
    link = link.replace("\\", "/").lstrip("/")
    names = zf.namelist()
    folder = posixpath.dirname(main_name)
    for cand in (link, posixpath.join(folder, link) if folder else link):
        if cand in names:
            return cand
    base = posixpath.basename(link)
    hits = [n for n in names if posixpath.basename(n) == base]
    if len(hits) == 1:
        return hits[0]
    raise InputFormatError(f"{name!r}: main.xml links to {link!r}, which is not in the archive")


#: Most bytes main.xml (or main.checksum) may inflate to: it describes, it holds no heights
#: unless a DataList does (then a few bytes per value).
MAX_XML_BYTES = 64 * 2**20


def _read_member(zf, member, name, expected=None, limit=MAX_XML_BYTES):
    """The bytes of archive member ``member``, inflated through a size-checked stream.

    ``expected`` is the size the XML declares (data.bin: SizeX x SizeY x item size): the
    read stops there and one byte more is a refusal, so a member that inflates past what
    the file declares never takes more memory than the declaration. Without a
    declaration, ``limit`` bounds the read. Damaged members (bad CRC, corrupt deflate
    stream, encrypted, an unsupported method such as Deflate64) are one-line errors.
    """
    bound = limit if expected is None else expected
    what = f"{name!r}: {member}"
    try:
        info = zf.getinfo(member)
        if info.flag_bits & 0x1:
            raise InputFormatError(f"{what} is encrypted: roughcontact reads unencrypted X3P "
                                   f"files only; extract it with its password first")
        if info.file_size > bound:
            raise InputFormatError(
                f"{what} declares {info.file_size} bytes in the ZIP directory, more than the "
                f"{bound} bytes {'main.xml declares' if expected is not None else 'allowed'}: "
                f"the file is damaged or not an X3P file")
        with zf.open(info) as fh:
            data = fh.read(bound + 1)
    except (zipfile.BadZipFile, zlib.error, EOFError) as exc:
        raise InputFormatError(f"{what} is damaged ({exc}): the archive cannot be read") from None
    except NotImplementedError as exc:  # zipfile: Deflate64, implode, ...
        raise InputFormatError(f"{what} uses an unsupported ZIP compression ({exc}): "
                               f"re-save the file with plain deflate") from None
    except RuntimeError as exc:  # zipfile: "File ... is encrypted, password required"
        raise InputFormatError(f"{what} cannot be read: {exc}") from None
    if len(data) > bound:
        raise InputFormatError(f"{what} inflates to more than {bound} bytes "
                               f"({'the size main.xml declares' if expected is not None else 'the limit'}): "
                               f"the file is damaged or not an X3P file")
    return data


def _check_md5(data: bytes, expected: str | None, what: str, name: str):
    if not expected:
        return None
    actual = hashlib.md5(data).hexdigest()
    ok = actual.lower() == expected.strip().lower()
    if not ok:
        warnings.warn(
            f"{name!r}: MD5 checksum of {what} is {actual}, the file states {expected.strip()}: "
            f"the file may be damaged or edited",
            X3PChecksumWarning, stacklevel=4,
        )
    return ok


def _valid_points_link(link, record3):
    """(ValidPointsLink text, the element holding it) or (None, None).

    ISO 5436-2's schema puts it in ``Record3/DataLink`` next to ``PointDataLink``; some
    writers put it directly in ``Record3``. Both are read.
    """
    for holder in (link, record3):
        text = _text(holder, "ValidPointsLink")
        if text is not None:
            return text, holder
    return None, None


def _axis(record1, axis, name, required):
    elem = _path(record1, "Axes", axis)
    if elem is None:
        if required:
            raise InputFormatError(f"{name!r}: main.xml has no Record1/Axes/{axis}")
        return None, 0.0
    kind = (_text(elem, "AxisType") or "I").upper()
    if kind != "I":
        raise InputFormatError(
            f"{name!r}: axis {axis} is of type {kind!r}; only incremental axes (I) are "
            f"supported (a uniform grid)"
        )
    inc = _float(elem, ("Increment",), name)
    off = _float(elem, ("Offset",), name, 0.0)
    if inc is None:
        if required:
            raise MetadataError(f"{name!r}: axis {axis} has no Increment: the pixel size is unknown")
        return None, off
    if not (np.isfinite(inc) and inc > 0):
        raise MetadataError(f"{name!r}: axis {axis} Increment = {inc!r} m is not positive")
    return inc, off


@dataclass(frozen=True)
class X3pLayout:
    """What main.xml says about the points (Record1 and Record3/MatrixDimension).

    feature : "SUR" or "PRF"
    cx_inc, cy_inc : float or None [m]     spacing (cy_inc None for a profile without CY)
    cx_off, cy_off : float [m]             position of the first point
    dtype_code : "I", "L", "F" or "D"      CZ DataType
    z_inc, z_off : float [m]               CZ scaling of integer data, and offset
    sx, sy : int                           SizeX, SizeY
    """

    feature: str
    cx_inc: float
    cx_off: float
    cy_inc: float | None
    cy_off: float
    dtype_code: str
    z_inc: float
    z_off: float
    sx: int
    sy: int

    @property
    def n(self) -> int:
        return self.sx * self.sy

    @property
    def dtype(self) -> np.dtype:
        return DATA_TYPES[self.dtype_code]


@dataclass(frozen=True)
class X3pPoints:
    """The raw values in data order (x fastest), their validity and the MD5 results.

    raw : ndarray, shape (n,)         as stored (integers not yet scaled)
    valid : ndarray of bool or None   the ValidPointsLink bits or empty Datum; None: all
    checksums : dict                  "data", "valid": True (ok), False (mismatch), None
    """

    raw: np.ndarray
    valid: np.ndarray | None
    checksums: dict


def _open_main(zf, name):
    """(main.xml's member name, its root element); main.checksum checked if present."""
    main_name = _find_main(zf, name)
    main_bytes = _read_member(zf, main_name, name)
    try:
        root = ET.fromstring(main_bytes)
    except ET.ParseError as exc:
        raise InputFormatError(f"{name!r}: main.xml is not valid XML: {exc}") from None
    if _local(root.tag) not in ROOT_NAMES:
        raise InputFormatError(
            f"{name!r}: main.xml root is {_local(root.tag)!r}, not one of "
            f"{', '.join(ROOT_NAMES)}: not an X3P file"
        )
    checksum_name = posixpath.join(posixpath.dirname(main_name), "main.checksum")
    if checksum_name in zf.namelist():
        stated = _read_member(zf, checksum_name, name).decode("ascii", errors="replace").split()
        _check_md5(main_bytes, stated[0] if stated else None, "main.xml", name)
    return main_name, root


def _layout(root, name) -> X3pLayout:
    """Record1 (feature, axes) and Record3's matrix size, checked."""
    record1 = _child(root, "Record1")
    record3 = _child(root, "Record3")
    if record1 is None or record3 is None:
        raise InputFormatError(f"{name!r}: main.xml lacks Record1 or Record3")
    feature = (_text(record1, "FeatureType") or "").upper()
    if feature not in ("SUR", "PRF"):
        raise InputFormatError(
            f"{name!r}: FeatureType {feature or '(none)'!r} is not supported: "
            f"SUR (areal) and PRF (profile) are"
        )
    cx_inc, cx_off = _axis(record1, "CX", name, required=True)
    cy_inc, cy_off = _axis(record1, "CY", name, required=feature == "SUR")
    cz = _path(record1, "Axes", "CZ")
    if cz is None:
        raise InputFormatError(f"{name!r}: main.xml has no Record1/Axes/CZ")
    dtype_code = (_text(cz, "DataType") or "D").upper()
    if dtype_code not in DATA_TYPES:
        raise InputFormatError(f"{name!r}: CZ DataType {dtype_code!r} is not one of I, L, F, D")
    sx, sy = _matrix_size(record3, feature, name)
    return X3pLayout(feature, cx_inc, cx_off, cy_inc, cy_off, dtype_code,
                     _float(cz, ("Increment",), name, 1.0), _float(cz, ("Offset",), name, 0.0),
                     sx, sy)


def _matrix_size(record3, feature, name) -> tuple[int, int]:
    dims = _child(record3, "MatrixDimension")
    try:
        sx = int(_text(dims, "SizeX"))
        sy = int(_text(dims, "SizeY") or 1)
        sz = int(_text(dims, "SizeZ") or 1)
    except (TypeError, ValueError):
        raise InputFormatError(f"{name!r}: Record3/MatrixDimension SizeX/SizeY are missing") from None
    if sz != 1:
        raise InputFormatError(f"{name!r}: SizeZ = {sz}; only one layer (SizeZ = 1) is supported")
    if feature == "PRF" and sy != 1:
        raise InputFormatError(f"{name!r}: a PRF (profile) has SizeY = {sy}, expected 1")
    if sx < 1 or sy < 1:
        raise InputFormatError(f"{name!r}: Record3/MatrixDimension SizeX = {sx}, SizeY = {sy}: "
                               f"both must be positive")
    return sx, sy


def _linked_points(zf, link, record3, lay: X3pLayout, main_name, name) -> X3pPoints:
    """The binary data.bin (and valid.bin) a DataLink names, size- and MD5-checked."""
    n, dtype = lay.n, lay.dtype
    member = _member(zf, _text(link, "PointDataLink") or "bindata/data.bin", main_name, name)
    raw_bytes = _read_member(zf, member, name, expected=n * dtype.itemsize)
    checksums = {"data": _check_md5(raw_bytes, _text(link, "MD5ChecksumPointData"), member,
                                    name)}
    if len(raw_bytes) != n * dtype.itemsize:
        raise InputFormatError(
            f"{name!r}: {member} holds {len(raw_bytes)} bytes, expected {n * dtype.itemsize} "
            f"({lay.sx} x {lay.sy} values of type {lay.dtype_code})"
        )
    raw = np.frombuffer(raw_bytes, dtype=dtype).astype(float)
    valid = None
    vlink, vholder = _valid_points_link(link, record3)
    if vlink is not None:
        vmember = _member(zf, vlink, main_name, name)
        vbytes = _read_member(zf, vmember, name, expected=(n + 7) // 8 + 64)  # padding
        checksums["valid"] = _check_md5(vbytes, _text(vholder, "MD5ChecksumValidPoints"),
                                        vmember, name)
        if len(vbytes) * 8 < n:
            raise InputFormatError(f"{name!r}: {vmember} holds {len(vbytes) * 8} bits for {n} points")
        bits = np.unpackbits(np.frombuffer(vbytes, dtype=np.uint8), bitorder="little")
        valid = bits[:n].astype(bool)
    return X3pPoints(raw, valid, checksums)


def _listed_points(record3, lay: X3pLayout, name) -> X3pPoints:
    """The Datum elements of a DataList: one value each, empty = invalid."""
    dlist = _child(record3, "DataList")
    if dlist is None:
        raise InputFormatError(f"{name!r}: Record3 has neither DataLink nor DataList")
    data = [c for c in dlist if _local(c.tag) == "Datum"]
    if len(data) != lay.n:
        raise InputFormatError(f"{name!r}: DataList has {len(data)} Datum, expected {lay.n}")
    raw = np.empty(lay.n)
    valid = np.ones(lay.n, dtype=bool)
    for i, d in enumerate(data):
        t = (d.text or "").strip()
        if ";" in t:
            t = t.split(";")[-1].strip()
        if not t:
            raw[i] = np.nan
            valid[i] = False
            continue
        try:
            raw[i] = float(t)
        except ValueError:
            raise InputFormatError(f"{name!r}: Datum {i} = {t!r} is not a number") from None
    return X3pPoints(raw, valid, {})


def _heights(lay: X3pLayout, pts: X3pPoints) -> tuple[np.ndarray, np.ndarray]:
    """(heights [mm] (sy, sx), NaN where invalid; valid mask): CZ scaling applied."""
    z_m = lay.z_off + pts.raw * lay.z_inc if lay.dtype_code in "IL" else pts.raw + lay.z_off
    finite = np.isfinite(z_m)
    valid = finite if pts.valid is None else (pts.valid & finite)
    z = np.where(valid, z_m * M_TO_MM, np.nan).reshape(lay.sy, lay.sx)
    return z, valid.reshape(lay.sy, lay.sx)


def _metadata(root, lay: X3pLayout, unit, valid, checksums) -> dict:
    rec2 = _child(root, "Record2")
    inst = _path(rec2, "Instrument")
    meta = {
        "format": "x3p", "feature_type": lay.feature, "height_unit": unit, "length_unit": "m",
        "z_data_type": lay.dtype_code, "x_offset_mm": lay.cx_off * M_TO_MM,
        "y_offset_mm": lay.cy_off * M_TO_MM, "n_invalid": int((~valid).sum()),
    }
    for key, value in (("date", _text(rec2, "Date")),
                       ("instrument", " ".join(filter(None, (_text(inst, "Manufacturer"),
                                                             _text(inst, "Model"))))),
                       ("comment", _text(rec2, "Comment"))):
        if value:
            meta[key] = value
    for key, ok in checksums.items():
        if ok is not None:
            meta[f"md5_{key}"] = "ok" if ok else "mismatch"
    return meta


def read(path, options, rows=None) -> HeightMap:
    """The map of an X3P file: main.xml's layout, the points, heights [mm], metadata."""
    name = path.name
    try:
        zf = zipfile.ZipFile(path)
    except zipfile.BadZipFile as exc:
        raise InputFormatError(f"{name!r} is not a valid ZIP archive (X3P): {exc}") from None
    with zf:
        main_name, root = _open_main(zf, name)
        lay = _layout(root, name)
        record3 = _child(root, "Record3")
        link = _child(record3, "DataLink")
        pts = (_linked_points(zf, link, record3, lay, main_name, name) if link is not None
               else _listed_points(record3, lay, name))
    z, valid = _heights(lay, pts)
    single = lay.sy == 1
    file_dy = None if (single or lay.cy_inc is None) else lay.cy_inc * M_TO_MM
    dx, dy = resolve_spacing(lay.cx_inc * M_TO_MM, file_dy, options, name, single)
    unit, _ = resolve_height_unit("m", options, name)
    return HeightMap(z, dx=dx, dy=dy, valid=None if valid.all() else valid,
                     metadata=_metadata(root, lay, unit, valid, pts.checksums), source=path)


class X3pReader(Reader):
    """ISO 5436-2 (X3P): a ZIP of main.xml and the binary point data."""

    name = "x3p"
    description = "ISO 5436-2 XML+binary ZIP archive (X3P)"
    extensions = (".x3p",)
    magic = (ZIP_MAGIC,)

    read = staticmethod(read)  # the module's function: (path, options, rows=None)

    def refuse(self, name: str) -> str:
        return f"{name!r} has the .x3p extension but is not a ZIP archive: not an ISO 5436-2 file"
