"""Minimal image codecs: PNG (8- and 16-bit, ISO/IEC 15948) and binary PPM.

It lives in the base package because every layer reads or writes pictures: the
reference renderer writes linear 8/16-bit PNGs, POV-Ray's 16-bit output is read
back exactly (Pillow reduces 16-bit RGB to 8 bits), OpenSCAD's previews are
decoded for classification.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import numpy as np

_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_CHANNELS = {0: 1, 2: 3, 4: 2, 6: 4}


class PngError(ValueError):
    """A file that is not a PNG this codec reads."""


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def encode(image: np.ndarray) -> bytes:
    """PNG bytes of an ``(H, W, 3)`` or ``(H, W)`` array of dtype uint8 or uint16."""
    if image.dtype not in (np.uint8, np.uint16) or image.ndim not in (2, 3):
        raise ValueError(f"expected an (H, W[, 3]) uint8 or uint16 array, got {image.shape} {image.dtype}")
    h, w = image.shape[:2]
    colour = 2 if image.ndim == 3 else 0
    depth = 8 if image.dtype == np.uint8 else 16
    rows = image.astype(">u2" if depth == 16 else np.uint8).reshape(h, -1)
    raw = np.concatenate([np.zeros((h, 1), np.uint8), rows.view(np.uint8).reshape(h, -1)], axis=1)
    header = struct.pack(">IIBBBBB", w, h, depth, colour, 0, 0, 0)
    return (
        _SIGNATURE + _chunk(b"IHDR", header) + _chunk(b"IDAT", zlib.compress(raw.tobytes(), 6)) + _chunk(b"IEND", b"")
    )


def _create_unique(path: Path) -> tuple[int, Path]:
    """A new file beside ``path`` with a name no other process or thread uses, opened for writing.

    Unlike ``tempfile.mkstemp`` the file is created with mode 0666 less the umask, so the file it
    becomes has the permissions a plain ``open(path, "wb")`` would give it.
    """
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)
    while True:
        tmp = path.with_name(f".{path.name}.{secrets.token_hex(8)}.tmp")
        try:
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:  # pragma: no cover - 64 random bits
            continue


@contextlib.contextmanager
def atomic_output(path: str | Path) -> Iterator[BinaryIO]:
    """A binary file to write ``path``'s new content into, renamed onto ``path`` at the end.

    The content goes to a uniquely named temporary file in the same folder, so processes and
    threads writing the same path at once never share a temporary file; readers see the old
    file or the whole new one. If the block raises, the temporary file is removed and ``path``
    is left as it was.

    Parameters
    ----------
    path : str or Path
        The file to (re)place.

    Yields
    ------
    BinaryIO
        The open temporary file.
    """
    p = Path(path)
    fd, tmp = _create_unique(p)
    try:
        with os.fdopen(fd, "wb") as f:
            yield f
        os.replace(tmp, p)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def write_bytes_atomic(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_output`)."""
    with atomic_output(path) as f:
        f.write(data)


def write(path: str | Path, image: np.ndarray) -> None:
    """Write ``image`` as a PNG atomically (see :func:`atomic_output`)."""
    write_bytes_atomic(path, encode(image))


#: Rows quantised and compressed at a time by :func:`write_colour`.
BAND_ROWS = 256


def write_colour(path: str | Path, colour: np.ndarray, bits: int = 8) -> None:
    """Write linear ``(H, W, 3)`` colour as an 8- or 16-bit PNG (see :func:`quantize`),
    band by band: each band of :data:`BAND_ROWS` rows is quantised, filtered and
    compressed into its own IDAT chunk, so writing a picture needs memory for one band,
    not for copies of the whole picture (a 16384 x 16384 render holds 3 GB of colour)."""
    if colour.ndim != 3 or colour.shape[2] != 3 or bits not in (8, 16):
        raise ValueError(f"expected (H, W, 3) colour and 8 or 16 bits, got {colour.shape} and {bits}")
    h, w = colour.shape[:2]
    packer = zlib.compressobj(6)
    with atomic_output(path) as f:
        f.write(_SIGNATURE + _chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, bits, 2, 0, 0, 0)))
        for y0 in range(0, h, BAND_ROWS):
            band = quantize(colour[y0 : y0 + BAND_ROWS], bits)
            rows = band.astype(">u2" if bits == 16 else np.uint8).reshape(len(band), -1).view(np.uint8)
            raw = np.concatenate([np.zeros((len(band), 1), np.uint8), rows], axis=1)
            data = packer.compress(raw.tobytes())
            if data:
                f.write(_chunk(b"IDAT", data))
        f.write(_chunk(b"IDAT", packer.flush()) + _chunk(b"IEND", b""))


def _unfilter(data: bytes, h: int, stride: int, bpp: int) -> np.ndarray:
    out = np.zeros((h, stride), np.uint8)
    prev = np.zeros(stride, np.int32)
    pos = 0
    for y in range(h):
        ftype = data[pos]
        line = np.frombuffer(data, np.uint8, stride, pos + 1).astype(np.int32)
        pos += stride + 1
        if ftype == 0:
            cur = line
        elif ftype == 2:
            cur = (line + prev) & 0xFF
        elif ftype in (1, 3, 4):
            cur = np.zeros(stride, np.int32)
            for x in range(stride):
                a = cur[x - bpp] if x >= bpp else 0
                b = prev[x]
                c = prev[x - bpp] if x >= bpp else 0
                if ftype == 1:
                    pred = a
                elif ftype == 3:
                    pred = (a + b) >> 1
                else:
                    p = a + b - c
                    pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                    pred = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                cur[x] = (line[x] + pred) & 0xFF
        else:
            raise PngError(f"unknown PNG filter type {ftype} on row {y}")
        out[y] = cur
        prev = cur
    return out


@dataclass(frozen=True)
class PngHeader:
    """A PNG's IHDR: size, bits per sample, colour type (0 grey, 2 RGB, 3 palette, 4 grey +
    alpha, 6 RGBA) and interlace method."""

    width: int
    height: int
    depth: int
    colour: int
    interlace: int


def _chunks(data: bytes) -> Iterator[tuple[bytes, bytes]]:
    """(kind, body) of each chunk of PNG bytes, CRCs checked, up to IEND."""
    if not data.startswith(_SIGNATURE):
        raise PngError("not a PNG file (bad signature)")
    pos = len(_SIGNATURE)
    while True:
        if pos + 12 > len(data):
            raise PngError("truncated PNG (no IEND chunk)")
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + length]
        if len(body) != length or pos + 12 + length > len(data):
            raise PngError(f"truncated PNG (chunk {kind!r} cut short)")
        (crc,) = struct.unpack(">I", data[pos + 8 + length : pos + 12 + length])
        if crc != zlib.crc32(kind + body) & 0xFFFFFFFF:
            raise PngError(f"corrupt PNG (bad CRC in chunk {kind!r})")
        pos += 12 + length
        if kind == b"IEND":
            return
        yield kind, body


def header(data: bytes) -> PngHeader:
    """The IHDR of PNG bytes (the first chunk), without decoding the pixels."""
    if not data.startswith(_SIGNATURE):
        raise PngError("not a PNG file (bad signature)")
    if len(data) < 33 or data[12:16] != b"IHDR":
        raise PngError("PNG without IHDR")
    w, h, depth, colour, _, _, interlace = struct.unpack(">IIBBBBB", data[16:29])
    return PngHeader(w, h, depth, colour, interlace)


def decode(data: bytes) -> np.ndarray:
    """An ``(H, W, C)`` uint8 or uint16 array from non-interlaced PNG bytes (C = 1..4).

    Raises PngError for anything else: a bad signature, a truncated or corrupt file, an
    unsupported format.
    """
    idat, head = [], None
    for kind, body in _chunks(data):
        if kind == b"IHDR":
            head = header(data)
        elif kind == b"IDAT":
            idat.append(body)
    if head is None:
        raise PngError("PNG without IHDR")
    w, h, depth, colour, interlace = head.width, head.height, head.depth, head.colour, head.interlace
    if colour not in _CHANNELS or depth not in (8, 16) or interlace or not (w and h):
        raise PngError(f"unsupported PNG ({w}x{h}, colour type {colour}, depth {depth}, interlace {interlace})")
    channels = _CHANNELS[colour]
    bpp = channels * depth // 8
    try:
        pixels = zlib.decompress(b"".join(idat))
    except zlib.error as exc:
        raise PngError(f"corrupt PNG image data ({exc})") from None
    if len(pixels) != h * (w * bpp + 1):
        raise PngError(f"PNG image data has {len(pixels)} bytes, expected {h * (w * bpp + 1)} for {w}x{h}")
    raw = _unfilter(pixels, h, w * bpp, bpp)
    if depth == 16:
        return raw.view(">u2").astype(np.uint16).reshape(h, w, channels)
    return raw.reshape(h, w, channels)


def read(path: str | Path) -> np.ndarray:
    """Read a PNG file (see :func:`decode`)."""
    return decode(Path(path).read_bytes())


def quantize(colour: np.ndarray, bits: int = 8) -> np.ndarray:
    """Linear colour clamped to [0, 1] and rounded to ``bits`` (8 or 16), no gamma."""
    top = (1 << bits) - 1
    q = np.rint(np.clip(colour, 0.0, 1.0) * top)
    return q.astype(np.uint8 if bits == 8 else np.uint16)


def read_ppm(path: str | Path) -> np.ndarray:
    """An ``(H, W, 3)`` uint8 or uint16 array from a binary PPM (``P6``; maxval 255 or 65535).

    POV-Ray writes its exact 16-bit linear output this way (``+FP16``).
    """
    return decode_ppm(Path(path).read_bytes(), str(path))[0]


def decode_ppm(data: bytes, name: str = "PPM") -> tuple[np.ndarray, int]:
    """The pixels and the maxval of binary PPM bytes (``P6``, maxval 1..65535).

    Samples are returned as stored: uint8 for maxval up to 255, uint16 above. Raises
    PngError for a file that is not such a PPM or is truncated; ``name`` prefixes the message.
    """
    tokens: list[bytes] = []
    i = 0
    while len(tokens) < 4:
        while i < len(data) and data[i : i + 1].isspace():
            i += 1
        if data[i : i + 1] == b"#":
            while i < len(data) and data[i : i + 1] != b"\n":
                i += 1
            continue
        j = i
        while j < len(data) and not data[j : j + 1].isspace():
            j += 1
        if j == i:
            raise PngError(f"{name}: truncated PPM header")
        tokens.append(data[i:j])
        i = j
    if tokens[0] != b"P6":
        raise PngError(f"{name}: not a binary PPM (magic {tokens[0]!r})")
    if not all(t.isdigit() for t in tokens[1:]):
        raise PngError(f"{name}: PPM header {b' '.join(tokens[1:])!r} is not width, height and maxval")
    w, h, maxval = (int(t) for t in tokens[1:])
    if not (w and h and 1 <= maxval <= 65535):
        raise PngError(f"{name}: PPM of {w}x{h} with maxval {maxval}, expected a non-empty image, maxval 1..65535")
    dtype = np.dtype(">u2") if maxval > 255 else np.dtype(np.uint8)
    body = data[i + 1 : i + 1 + w * h * 3 * dtype.itemsize]
    if len(body) != w * h * 3 * dtype.itemsize:
        raise PngError(f"{name}: PPM body has {len(body)} bytes, expected {w * h * 3 * dtype.itemsize}")
    out = np.frombuffer(body, dtype).reshape(h, w, 3)
    return (out.astype(np.uint16) if maxval > 255 else out.copy()), maxval
