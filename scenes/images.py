"""Minimal image codecs: PNG (8- and 16-bit, ISO/IEC 15948) and binary PPM.

It lives in the base package because every layer reads or writes pictures: the
reference renderer writes linear 8/16-bit PNGs, POV-Ray's 16-bit output is read
back exactly (Pillow reduces 16-bit RGB to 8 bits), OpenSCAD's previews are
decoded for classification.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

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


def write(path: str | Path, image: np.ndarray) -> None:
    """Write ``image`` as a PNG atomically (a temporary file renamed into place)."""
    p = Path(path)
    tmp = p.with_name(f".{p.name}.tmp")
    tmp.write_bytes(encode(image))
    tmp.replace(p)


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


def decode(data: bytes) -> np.ndarray:
    """An ``(H, W, C)`` uint8 or uint16 array from non-interlaced PNG bytes (C = 1..4)."""
    if not data.startswith(_SIGNATURE):
        raise PngError("not a PNG file (bad signature)")
    pos, idat, header = 8, [], None
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + length]
        pos += 12 + length
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat.append(body)
        elif kind == b"IEND":
            break
    if header is None:
        raise PngError("PNG without IHDR")
    w, h, depth, colour, _, _, interlace = header
    if colour not in _CHANNELS or depth not in (8, 16) or interlace:
        raise PngError(f"unsupported PNG (colour type {colour}, depth {depth}, interlace {interlace})")
    channels = _CHANNELS[colour]
    bpp = channels * depth // 8
    raw = _unfilter(zlib.decompress(b"".join(idat)), h, w * bpp, bpp)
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
    data = Path(path).read_bytes()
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
            raise PngError(f"{path}: truncated PPM header")
        tokens.append(data[i:j])
        i = j
    if tokens[0] != b"P6":
        raise PngError(f"{path}: not a binary PPM (magic {tokens[0]!r})")
    w, h, maxval = (int(t) for t in tokens[1:])
    dtype = np.dtype(">u2") if maxval > 255 else np.dtype(np.uint8)
    body = data[i + 1 : i + 1 + w * h * 3 * dtype.itemsize]
    if len(body) != w * h * 3 * dtype.itemsize:
        raise PngError(f"{path}: PPM body has {len(body)} bytes, expected {w * h * 3 * dtype.itemsize}")
    out = np.frombuffer(body, dtype).reshape(h, w, 3)
    return out.astype(np.uint16) if maxval > 255 else out.copy()
