"""A user's own renderer under test, through a documented contract (README, "Put your
renderer under test").

The contract
------------
The renderer is a program run with an argv template, without a shell. The template's
placeholders are filled in per render:

``{scene}``
    the scene as an ``.RT`` file the harness writes (``scenes.write``: what the harness holds,
    read back exactly by ``scenes.read``);
``{width}``, ``{height}``
    the picture's size in pixels;
``{out}``
    an empty folder the program writes its pictures into;
``{nudge}``
    the nudge of this render as a share of the scene's size (0 but when the harness tests
    coincident faces). The scene written to ``{scene}`` is then already nudged (every
    subtracted or intersected operand grown by that share, ``csgcheck.scenes.transform.nudge``, as the
    translators' ``--nudge`` does), so any renderer can be asked for it; the value is for a
    renderer that wants to know.

The program runs in ``folder`` (the folder of the ``csgcheck.toml`` that declares it, or
the current folder for ``--renderer``), so relative paths in the command resolve as its
author wrote them.

``{{`` and ``}}`` stand for literal braces. Into ``{out}`` the program writes:

``colour.png`` (required)
    the picture, 8- or 16-bit, grey, grey + alpha, RGB or RGBA; its encoding is declared
    with the renderer: ``linear`` (the values are linear radiance in [0, 1]) or ``srgb`` (the
    sRGB transfer function, IEC 61966-2-1, undone before comparing).
``ids.png`` or ``ids.npy`` (optional)
    which primitive each pixel shows: ``ids.png`` a 16-bit grey PNG of the primitive's index
    in file order + 1 (0 background, 65535 a lamp); ``ids.npy`` an integer (H, W) array of
    the index (-1 background, -2 a lamp). With it the renderer gets classification and
    shading flags; without, shading flags only.

A program that cannot be started, exits with a non-zero code, runs past its timeout, or
writes a missing, unreadable, wrong-size or blank (one colour everywhere) picture is a failed
render: the failure, with the tail of the program's stderr, is shown on the console and the
report page, and the command exits 3.

What the renderer models of the thesis's shading is its declared :class:`~.model.RendererModel`
(``model``): the harness compares it with the reference's render of that model.
"""

from __future__ import annotations

import re
import string
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

import numpy as np

from csgcheck import scenes
from csgcheck.harness.renderers import hints, process, scratch
from csgcheck.harness.renderers.errors import ContractError
from csgcheck.harness.renderers.interface import RenderOutput, attempt
from csgcheck.harness.renderers.model import FULL, RendererModel
from csgcheck.harness.renderers.predictor import CoincidentShadowRays
from csgcheck.scenes import Scene, transform
from csgcheck.scenes.geometry import scene_extent
from csgcheck.scenes.ids import LAMP, LAMP_PNG
from csgcheck.scenes.request import RenderRequest
from csgcheck.scenes.rt_reader import quote

#: The placeholders an argv template may use.
PLACEHOLDERS = ("scene", "width", "height", "out", "nudge")
#: A renderer's name: what ``--renderers`` and the report call it.
NAME = re.compile(r"[a-z][a-z0-9_-]{0,31}")
#: ID value of a lamp in ``ids.png`` (one definition, for this reader and the writer, ``csgcheck render``).
LAMP_ID = LAMP_PNG


class ColourEncoding(StrEnum):
    """How ``colour.png`` encodes colour."""

    LINEAR = "linear"
    SRGB = "srgb"


def _values(scene_file, size: tuple[int, int], out, nudge: float = 0.0) -> dict[str, object]:
    """What the placeholders stand for (the sizes as integers, so ``{width:04d}`` works)."""
    return {
        "scene": str(scene_file),
        "width": int(size[0]),
        "height": int(size[1]),
        "out": str(out),
        "nudge": f"{nudge:.17g}",
    }


def check_template(argv: tuple[str, ...]) -> None:
    """Raise :class:`ContractError` unless every placeholder of ``argv`` is one of
    :data:`PLACEHOLDERS` and the braces are balanced."""
    if not argv:
        raise ContractError("the command is empty; expected a program and its arguments")
    for arg in argv:
        try:
            fields = [f for _, f, _, _ in string.Formatter().parse(arg) if f is not None]
        except ValueError as exc:
            raise ContractError(f"argument {arg!r}: {exc} (write {{{{ and }}}} for literal braces)") from None
        for f in fields:
            if f not in PLACEHOLDERS:
                raise ContractError(
                    f"argument {arg!r}: unknown placeholder {{{f}}}, expected one of "
                    + ", ".join(f"{{{p}}}" for p in PLACEHOLDERS)
                )
        try:  # a format spec or conversion that cannot apply ({width:x<}) fails here, not mid-run
            arg.format_map(_values("scene.rt", (64, 40), "out"))
        except (ValueError, TypeError) as exc:
            raise ContractError(f"argument {arg!r}: {exc}") from None


@dataclass(frozen=True)
class ExternalRenderer:
    """A user's renderer declared by name, argv template and colour encoding.

    Attributes
    ----------
    name : str
        Lower-case letters, digits, ``-`` and ``_`` (not a built-in renderer's name).
    argv : tuple of str
        The program and its arguments with placeholders (see the module docstring).
    colour : ColourEncoding
        The encoding of ``colour.png``.
    label : str
        Name for people (default: the name).
    timeout : float, optional
        Seconds a render may take (default the request's, else ``$CSGCHECK_TOOL_TIMEOUT``).
    model : RendererModel
        What it models of the thesis's shading (default all of it).
    folder : str, optional
        The folder it runs in, against which relative paths of ``argv`` resolve (None: the
        current folder when the render starts).
    lineage : frozenset of str
        What it shares with other renderers (``interface.Renderer``): a program that wraps
        the reference declares ``{"reference"}``, one that renders the manifold3d mesh
        ``{"manifold-mesh"}``; none declared, its own name (independent of every other).
    """

    name: str
    argv: tuple[str, ...]
    colour: ColourEncoding = ColourEncoding.SRGB
    label: str = ""
    timeout: float | None = None
    model: RendererModel = FULL
    folder: str | None = None
    lineage: frozenset[str] = frozenset()

    has_ids = True  # may give an ID map: whether it did is read from each output
    waits = True  # an outside program
    #: the nudge too: the harness writes the nudged scene it renders (see the module docstring)
    honours = frozenset({"size", "timeout", "nudge"})
    #: what the judge knows of a renderer of your own: which of coincident faces its shadow
    #: feelers meet is decided by its render of the nudged scene, as for the built-ins; nothing
    #: else of it is documented (its precision is taken as exact)
    predictors = (CoincidentShadowRays(),)
    #: advice beside its unexplained flags: a declaration its pictures contradict (hints.py)
    hints = (hints.advise,)

    def __post_init__(self):
        if not NAME.fullmatch(self.name):
            raise ContractError(
                f"renderer name {quote(self.name)}: expected a lower-case letter, then letters, digits, '-' or '_'"
            )
        object.__setattr__(self, "argv", tuple(str(a) for a in self.argv))
        check_template(self.argv)
        try:
            object.__setattr__(self, "colour", ColourEncoding(self.colour))
        except ValueError:
            raise ContractError(
                f"renderer {self.name}: colour {quote(str(self.colour))}, expected one of "
                + ", ".join(e.value for e in ColourEncoding)
            ) from None
        if not self.label:
            object.__setattr__(self, "label", self.name)
        if self.timeout is not None and not (self.timeout > 0 and self.timeout < float("inf")):
            raise ContractError(f"renderer {self.name}: timeout {quote(str(self.timeout), '')}, expected seconds > 0")
        if not isinstance(self.model, RendererModel):
            raise ContractError(f"renderer {self.name}: model {self.model!r} is not a RendererModel")
        if self.folder is not None:
            object.__setattr__(self, "folder", str(Path(self.folder).absolute()))
        lineage = (self.lineage,) if isinstance(self.lineage, str) else tuple(self.lineage)
        if not all(isinstance(x, str) and x.strip() for x in lineage):
            raise ContractError(f"renderer {self.name}: lineage {lineage!r}, expected names (strings)")
        object.__setattr__(self, "lineage", frozenset(lineage) or frozenset({self.name}))

    def version(self) -> str:
        return f"{self.label} ({' '.join(self.argv[:1])})"

    def command(self, scene_file: Path, size: tuple[int, int], out: Path, nudge: float = 0.0) -> list[str]:
        """The argv of one render, placeholders filled in."""
        return [a.format_map(_values(scene_file, size, out, nudge)) for a in self.argv]

    def render(self, scene: Scene, request: RenderRequest) -> RenderOutput:
        """Run the program on ``scene`` (see the module docstring); a failure is returned."""
        request = request.resolved(scene)
        with attempt(self) as out:
            out.colour, out.ids = self._run(scene, request)
        out.timings = {"wall_seconds": out.seconds}
        return out

    def _run(self, scene: Scene, request: RenderRequest) -> tuple[np.ndarray, np.ndarray | None]:
        timeout = self.timeout or request.timeout or process.default_timeout()
        with scratch.folder(self.name) as tmp:
            scene_file, folder = Path(tmp, "scene.rt"), Path(tmp, "out")
            folder.mkdir()
            written = transform.nudge(scene, request.nudge, scene_extent(scene)[0]) if request.nudge else scene
            scenes.write(written, scene_file)
            cmd = self.command(scene_file, request.size, folder, request.nudge)
            proc, _ = process.run(cmd, self.name, scene.name, timeout, tmp, self.folder or str(Path.cwd()))
            if proc.returncode != 0:
                raise process.ToolError(self.name, scene.name, f"exit code {proc.returncode}", proc.stderr)
            colour = read_colour(folder, request.size, self, scene.name, proc.stderr)
            ids = read_ids(folder, request.size, len(scene.primitives), self.name, scene.name, proc.stderr)
        return colour, ids


def srgb_to_linear(v: np.ndarray) -> np.ndarray:
    """The sRGB electro-optical transfer function (IEC 61966-2-1) on values in [0, 1]."""
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def read_colour(folder: Path, size, renderer: ExternalRenderer, scene: str, stderr: str) -> np.ndarray:
    """``colour.png`` as linear float32 RGB, checked (whole, 8/16-bit, of ``size``, not blank)."""
    path = folder / "colour.png"
    if not path.is_file():
        raise process.ToolError(renderer.name, scene, "wrote no colour.png into the output folder", stderr)
    path = _inside(folder, path, renderer.name, scene, stderr)
    img = process.read_picture(renderer.name, scene, path, size, stderr, "colour.png is unreadable")
    top = 65535.0 if img.dtype == np.uint16 else 255.0
    rgb = img[..., :3] if img.shape[2] >= 3 else np.repeat(img[..., :1], 3, axis=2)
    if np.all(rgb == rgb[0, 0]):
        raise process.ToolError(renderer.name, scene, "colour.png is blank (one colour everywhere)", stderr)
    value = rgb.astype(np.float64) / top
    if renderer.colour is ColourEncoding.SRGB:
        value = srgb_to_linear(value)
    return value.astype(np.float32)


def _inside(folder: Path, path: Path, name: str, scene: str, stderr: str) -> Path:
    """``path``, which must be a regular file in ``folder`` itself, not a symbolic link: a
    renderer's output folder holds its pictures, not a link to a file elsewhere (one
    symlinked to ``/etc/shadow`` would be read and quoted)."""
    if path.is_symlink() or path.resolve().parent != folder.resolve():
        raise process.ToolError(name, scene, f"{path.name} is a symbolic link; expected a file it wrote", stderr)
    return path


#: The first bytes of every ``.npy`` file (numpy.lib.format.MAGIC_PREFIX).
NPY_MAGIC = b"\x93NUMPY"


def _dtype_text(dtype: np.dtype) -> str:
    """``dtype`` as a message may show it: a plain one by its name, a structured one not
    (its field names are text of the file's)."""
    return "structured" if dtype.names is not None or dtype.subdtype is not None else str(dtype)


def _load_ids_npy(path: Path, size, name: str, scene: str, stderr: str) -> np.ndarray:
    """``ids.npy`` loaded once its header (numpy.lib.format) says it is a 2-d array of the
    picture's size and its file holds that many values: a header that claims 100000 x 100000
    must not make csgcheck allocate 75 GiB.

    No message quotes the file: numpy's own errors do (``read_magic``: "expected
    b'\\x93NUMPY', got b'root:x'"; a header it cannot parse is shown whole, numpy/lib/format.py
    ``_read_array_header``), and the file is whatever the renderer handed back, a hard link to
    ``/etc/shadow`` as well. Each check says what was wrong instead.
    """
    from numpy.lib import format as npy_format

    def refuse(why: str) -> process.ToolError:
        return process.ToolError(name, scene, f"ids.npy is {why}", stderr)

    try:
        with path.open("rb") as f:
            if f.read(len(NPY_MAGIC)) != NPY_MAGIC:
                raise refuse(f"not a .npy file: its first {len(NPY_MAGIC)} bytes are not \\x93NUMPY")
            major = f.read(2)[:1]
            if major not in (b"\x01", b"\x02", b"\x03"):
                raise refuse("not a .npy file of a format version numpy writes (1, 2 or 3)")
            f.seek(0)
            try:
                npy_format.read_magic(f)
                header = npy_format.read_array_header_1_0 if major == b"\x01" else npy_format.read_array_header_2_0
                shape, _, dtype = header(f)
            except (ValueError, SyntaxError, TypeError):
                raise refuse("a .npy file whose header numpy.lib.format cannot read") from None
            offset = f.tell()
        body = path.stat().st_size - offset
    except OSError as exc:
        raise refuse(f"unreadable ({exc.strerror or type(exc).__name__})") from None
    if len(shape) != 2 or dtype.kind not in "iu" or dtype.hasobject:
        raise refuse(f"a {len(shape)}-d {_dtype_text(dtype)} array; expected a 2-d integer one")
    process.check_size(name, scene, shape[1], shape[0], size, stderr)
    if body != shape[0] * shape[1] * dtype.itemsize:
        raise refuse(f"{body} bytes of data, not its {shape} {dtype}")
    try:
        return np.load(path, allow_pickle=False)
    except (OSError, ValueError):
        raise refuse("unreadable (numpy.load refused it)") from None


def read_ids(folder: Path, size, primitives: int, name: str, scene: str, stderr: str) -> np.ndarray | None:
    """``ids.png`` or ``ids.npy`` as an int32 ID map (-1 background, -2 a lamp), checked; None
    when the program wrote neither."""
    png, npy = folder / "ids.png", folder / "ids.npy"
    if png.is_file():
        img = process.read_picture(
            name, scene, _inside(folder, png, name, scene, stderr), size, stderr, "ids.png is unreadable"
        )
        if img.dtype != np.uint16 or img.shape[2] != 1:
            raise process.ToolError(
                name,
                scene,
                f"ids.png has {img.shape[2]} channel(s) of {img.dtype.itemsize * 8} bits; expected "
                "one 16-bit grey channel",
                stderr,
            )
        raw = img[..., 0].astype(np.int64)
        ids = np.where(raw == LAMP_ID, LAMP, raw - 1)
    elif npy.is_file():
        ids = _load_ids_npy(_inside(folder, npy, name, scene, stderr), size, name, scene, stderr)
        if ids.ndim != 2 or not np.issubdtype(ids.dtype, np.integer):
            raise process.ToolError(
                name,
                scene,
                f"ids.npy is a {ids.ndim}-d {_dtype_text(ids.dtype)} array; expected a 2-d integer one",
                stderr,
            )
    else:
        return None
    process.check_size(name, scene, ids.shape[1], ids.shape[0], size, stderr)
    bad = (ids < -2) | (ids >= primitives)
    if bad.any():
        value = int(ids[bad][0])
        raise process.ToolError(
            name,
            scene,
            f"the ID map names primitive {value}; the scene has {primitives} (0 to {primitives - 1})",
            stderr,
        )
    return ids.astype(np.int32)
