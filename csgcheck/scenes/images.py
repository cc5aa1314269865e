"""Pictures in and out: PNG (8- and 16-bit, ISO/IEC 15948).

It lives in the base package because every layer reads or writes pictures: the
reference renderer writes linear 8/16-bit PNGs, POV-Ray's 16-bit output is read
back exactly, OpenSCAD's previews and a user's renderer's pictures are decoded.

Reading is libraries' work: Pillow reads the header (its decompression-bomb check), libpng
through imagecodecs the pixels (16-bit RGB exactly, which Pillow reduces to 8 bits). Writing
is done here because :func:`write_colour` streams a picture band by band (one band of
memory for a 16384 x 16384 render), which neither library offers; the encoder writes only
unfiltered 8/16-bit RGB or grey, which libpng reads back in the tests.
"""

from __future__ import annotations

import contextlib
import errno
import io
import os
import secrets
import stat
import struct
import warnings
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

import numpy as np

_SIGNATURE = b"\x89PNG\r\n\x1a\n"


class ImageError(ValueError):
    """A picture that cannot be read: not a whole PNG, or larger than it may be."""


class SizeMismatchError(ImageError):
    """A picture of another size than the one asked for (found from its header)."""

    def __init__(self, width: int, height: int, size: tuple[int, int]):
        super().__init__(f"the picture is {width}x{height}, expected {size[0]}x{size[1]}")
        self.width, self.height = width, height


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


def create_unique(path: Path, dir_fd: int | None = None) -> tuple[int, Path]:
    """A new file beside ``path`` with a name no other process or thread uses, opened for writing.

    Unlike ``tempfile.mkstemp`` the file is created with mode 0666 less the umask, so the file it
    becomes has the permissions a plain ``open(path, "wb")`` would give it. ``O_EXCL`` with
    ``O_CREAT`` never follows a link at the name (open(2)), ``O_NOFOLLOW`` says so twice;
    ``dir_fd``: ``path`` is relative to that open folder.
    """
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0)
    while True:
        tmp = path.with_name(f".{path.name}.{secrets.token_hex(8)}.tmp")
        try:
            return os.open(tmp, flags, 0o666, dir_fd=dir_fd), tmp
        except FileExistsError:  # pragma: no cover - 64 random bits
            continue


def require_replaceable(path: Path, dir_fd: int | None = None) -> None:
    """Raise OSError (EEXIST) unless ``path`` is absent or a regular file: the rename that
    ends :func:`atomic_output` would replace a symlink, a device or a FIFO itself (``-o
    /dev/stdout`` as root), which no output of csgcheck may do (``dir_fd``: ``path`` is
    relative to that open folder)."""
    try:
        mode = os.lstat(path, dir_fd=dir_fd).st_mode
    except FileNotFoundError:
        return
    if not stat.S_ISREG(mode):
        kind = "a symbolic link" if stat.S_ISLNK(mode) else "a folder" if stat.S_ISDIR(mode) else "not a regular file"
        raise FileExistsError(errno.EEXIST, f"{kind}; csgcheck replaces only regular files", str(path))


@contextlib.contextmanager
def atomic_output(path: str | Path, dir_fd: int | None = None) -> Iterator[BinaryIO]:
    """A binary file to write ``path``'s new content into, renamed onto ``path`` at the end.

    The content goes to a uniquely named temporary file in the same folder, so processes and
    threads writing the same path at once never share a temporary file; readers see the old
    file or the whole new one. If the block raises, the temporary file is removed and ``path``
    is left as it was.

    Parameters
    ----------
    path : str or Path
        The file to (re)place.
    dir_fd : int, optional
        An open folder ``path`` is relative to (``os.open``'s ``dir_fd``): the caller has
        walked to it without following links (:mod:`csgcheck.harness.report.output_dir`).

    Yields
    ------
    BinaryIO
        The open temporary file.
    """
    p = Path(path)
    require_replaceable(p, dir_fd)
    fd, tmp = create_unique(p, dir_fd)
    try:
        with os.fdopen(fd, "wb") as f:
            yield f
        os.replace(tmp, p, src_dir_fd=dir_fd, dst_dir_fd=dir_fd)  # rename(2) replaces a link, never follows it
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp, dir_fd=dir_fd)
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


#: Bytes a PNG may hold beyond its pixels' raw size (chunks, text, deflate's framing):
#: a file larger than that for the size it declares is refused unread.
PNG_SLACK = 1 << 20


def _raw_bytes(width: int, height: int) -> int:
    """The largest a PNG of that size can be uncompressed: four 16-bit samples a pixel
    and a filter byte a row (deflate's stored blocks add 5 bytes in 65535)."""
    raw = height * (width * 8 + 1)
    return raw + raw // 13000 + 64


def png_size(data: bytes) -> tuple[int, int]:
    """The (width, height) a PNG declares, read by Pillow without decoding the pixels.

    Raises ImageError for bytes that are not a PNG, or that declare more pixels than
    Pillow's decompression-bomb limit (twice ``PIL.Image.MAX_IMAGE_PIXELS``, about 13378
    squared: a few kilobytes may declare a picture of gigabytes); below it Pillow only
    warns, and the warning is not shown. No message quotes the bytes: a picture a user's
    renderer hands back may be a hard link to any file (Pillow's ``SyntaxError`` names a
    broken chunk by its bytes, ``PIL/PngImagePlugin.py`` ``ChunkStream.read``).
    """
    from PIL import Image

    if data[: len(_SIGNATURE)] != _SIGNATURE:
        raise ImageError(f"not a PNG: its first {len(_SIGNATURE)} bytes are not the PNG signature")

    # for the whole process: warnings.catch_warnings "is not thread-safe" (Python's
    # documentation of it), and a worker of the engine reads pictures on several threads
    warnings.filterwarnings("ignore", category=Image.DecompressionBombWarning)
    try:
        with Image.open(io.BytesIO(data), formats=["PNG"]) as im:
            return im.size
    except Image.DecompressionBombError as exc:
        raise ImageError(f"refused by the decompression-bomb check of Pillow: {exception_text(exc)}") from None
    except (OSError, ValueError, SyntaxError, EOFError) as exc:  # what Pillow raises for a broken header
        raise ImageError(f"not a readable PNG: Pillow cannot read its header ({type(exc).__name__})") from None


def decode(data: bytes, size: tuple[int, int] | None = None) -> np.ndarray:
    """An ``(H, W, C)`` uint8 or uint16 array (C = 1..4) from PNG bytes, of any colour type,
    bit depth or interlace, decoded by libpng (imagecodecs): 16-bit samples exactly, which
    Pillow cannot (it reduces 16-bit RGB to 8 bits).

    The header is checked first (:func:`png_size`): a picture of other than ``size``
    (width, height; None: any) or too large is refused before it is decoded. Raises
    ImageError for anything not a whole PNG (SizeMismatchError for one of another size).
    """
    import imagecodecs

    width, height = png_size(data)
    if size is not None and (width, height) != tuple(size):
        raise SizeMismatchError(width, height, size)
    try:
        img = imagecodecs.png_decode(data)
    except Exception as exc:  # imagecodecs.PngError and whatever libpng reports for a broken file
        raise ImageError(f"corrupt PNG ({exception_text(exc)})") from None
    img = img[..., None] if img.ndim == 2 else img
    if img.shape[:2] != (height, width) or img.dtype not in (np.uint8, np.uint16):
        raise ImageError(f"the PNG decodes to {img.shape} {img.dtype}, not its declared {width}x{height}")
    return img


def read(path: str | Path, size: tuple[int, int] | None = None) -> np.ndarray:
    """Read a PNG file (see :func:`decode`) that must be a regular file no larger than a PNG
    of ``size`` (or of the largest picture the CLI renders, 16384 x 16384) can be: a device,
    a FIFO or a sparse file of gigabytes is refused without reading it."""
    p = Path(path)
    try:
        st = p.stat()
    except OSError as exc:
        raise ImageError(f"cannot read it ({exc.strerror})") from None
    if not stat.S_ISREG(st.st_mode):
        raise ImageError("not a regular file")
    w, h = size if size is not None else (16384, 16384)
    if st.st_size > _raw_bytes(w, h) + PNG_SLACK:
        raise ImageError(f"{st.st_size} bytes, more than any PNG of {w}x{h} pixels holds")
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise ImageError(f"cannot read it ({exc.strerror})") from None
    return decode(data, size)


def exception_text(exc: BaseException, limit: int = 120) -> str:
    """An exception's message on one line, cut to ``limit`` characters (a library may quote
    its input): for the errors that report a picture or a tool's output unreadable."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= limit else text[: limit - 1] + "\u2026"


def quantize(colour: np.ndarray, bits: int = 8) -> np.ndarray:
    """Linear colour clamped to [0, 1] and rounded to ``bits`` (8 or 16), no gamma."""
    top = (1 << bits) - 1
    q = np.rint(np.clip(colour, 0.0, 1.0) * top)
    return q.astype(np.uint8 if bits == 8 else np.uint16)
