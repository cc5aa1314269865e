"""Argument helpers shared by the subcommands: argparse types that refuse what a command
cannot use (NaN, infinities, out-of-range numbers, pictures too small for SSIM), and checks of
output paths made before any work is done."""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import re
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

from csgcheck import scenes
from csgcheck.harness.errors import UsageError
from csgcheck.harness.report.log_text import log_lines
from csgcheck.scenes import Scene, images

#: Largest picture side the commands accept.
MAX_SIDE = 16384
#: Smallest side SSIM can take: scikit-image's Gaussian window for Wang et al.'s sigma 1.5
#: (``csgcheck.harness.judge.metrics.ssim``; truncated at 3.5 sigma) is ``2 * int(3.5 * 1.5 + 0.5) + 1`` wide.
SSIM_MIN_SIDE = 11
#: Multipliers of the --max-memory suffixes (binary: 1K = 1024 bytes).
MEMORY_UNITS = {"": 1, "K": 1 << 10, "M": 1 << 20, "G": 1 << 30, "T": 1 << 40}
#: Largest --max-memory (bytes): a pebibyte, as ``$CSGCHECK_MAX_MEMORY``.
MAX_MEMORY = 1 << 50


#: Longest argument echoed whole in an error line; a longer one is shown by its start and length.
MAX_SHOWN = 40


def say(text: str = "", *, file=None, end: str = "\n", flush: bool = False) -> None:
    """Print a command's text as plain log lines (:func:`~csgcheck.harness.report.log_text.log_lines`):
    a scene's name is its file's, and no line of it may read as a workflow command in CI."""
    print(log_lines(text), file=file if file is not None else sys.stdout, end=end, flush=flush)


def shown(text: str) -> str:
    """``text`` as an error line quotes it: whole up to :data:`MAX_SHOWN` characters, else its
    start and its length (a 5000-digit number must not make a 5000-character line)."""
    return text if len(text) <= MAX_SHOWN else f"{text[:20]}... ({len(text)} characters)"


def _size(text: str, low: int, why: str = "") -> tuple[int, int]:
    m = re.fullmatch(r"([0-9]+)[xX]([0-9]+)", text.strip())
    if not m:
        raise argparse.ArgumentTypeError(f"'{shown(text)}' is not WxH (e.g. 640x400)")
    # a side of more digits than MAX_SIDE has is out of range (and int() refuses 4300 digits)
    w, h = (int(g) if len(g) <= len(str(MAX_SIDE)) else MAX_SIDE + 1 for g in m.groups())
    if not (low <= w <= MAX_SIDE and low <= h <= MAX_SIDE):
        raise argparse.ArgumentTypeError(f"'{shown(text)}': expected {low} <= W, H <= {MAX_SIDE}{why}")
    return w, h


def size_arg(text: str) -> tuple[int, int]:
    """``WxH`` as a pair of ints from 1 to :data:`MAX_SIDE` (argparse type)."""
    return _size(text, 1)


def ssim_size_arg(text: str) -> tuple[int, int]:
    """``WxH`` for the commands that compute SSIM: each side at least :data:`SSIM_MIN_SIDE`."""
    return _size(text, SSIM_MIN_SIDE, f" (SSIM's {SSIM_MIN_SIDE}x{SSIM_MIN_SIDE} Gaussian window needs at least that)")


def require_ssim_size(size: tuple[int, int], what: str) -> None:
    """A UsageError unless ``size`` (e.g. a scene's own XRES x YRES) is large enough for SSIM."""
    if min(size) < SSIM_MIN_SIDE:
        raise UsageError(
            f"{what}: {size[0]}x{size[1]} is smaller than SSIM's {SSIM_MIN_SIDE}x{SSIM_MIN_SIDE} window; "
            f"give --size WxH with W, H >= {SSIM_MIN_SIDE}"
        )


def _ascii(text: str, kind: Callable[[str], float]) -> float:
    """``kind(text)`` for ASCII text only (ValueError otherwise): Python's ``int`` and
    ``float`` also take other scripts' digits (``int("٣٣")`` is 33)."""
    if not text.isascii():
        raise ValueError(text)
    return kind(text)


def _bound(low: float | None, high: float | None, low_inclusive: bool, high_inclusive: bool) -> str:
    parts = []
    if low is not None:
        parts.append(f"{low:g} {'<=' if low_inclusive else '<'} ")
    parts.append("x")
    if high is not None:
        parts.append(f" {'<=' if high_inclusive else '<'} {high:g}")
    return "".join(parts)


def finite_float(
    low: float | None = None,
    high: float | None = None,
    *,
    low_inclusive: bool = True,
    high_inclusive: bool = True,
) -> Callable[[str], float]:
    """An argparse type: a finite float within [low, high] (either end open or absent).

    Parameters
    ----------
    low, high : float, optional
        The bounds; None for none.
    low_inclusive, high_inclusive : bool
        Whether each bound itself is allowed.

    Returns
    -------
    callable
        ``str -> float``, raising ``argparse.ArgumentTypeError`` for text that is not a number,
        NaN, an infinity or a number out of range.
    """
    wanted = _bound(low, high, low_inclusive, high_inclusive)

    def parse(text: str) -> float:
        try:
            value = _ascii(text, float)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{shown(text)}' is not a number (expected {wanted})") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"'{shown(text)}' is not finite (expected {wanted})")
        too_low = low is not None and (value < low or (value == low and not low_inclusive))
        too_high = high is not None and (value > high or (value == high and not high_inclusive))
        if too_low or too_high:
            raise argparse.ArgumentTypeError(f"{shown(text)} is out of range (expected {wanted})")
        return value

    parse.__name__ = "finite_float"
    return parse


def int_range(low: int, high: int | None = None, what: str = "") -> Callable[[str], int]:
    """An argparse type: an int from ``low`` to ``high`` (None: no upper bound); ``what``
    names the value in the messages (``samples 17 is out of range ...``)."""
    wanted = f"an integer from {low}" + (f" to {high}" if high is not None else " up")
    label = f"{what} " if what else ""

    def parse(text: str) -> int:
        try:
            value = _ascii(text, int)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{label}'{shown(text)}' is not an integer (expected {wanted})") from None
        if value < low or (high is not None and value > high):
            raise argparse.ArgumentTypeError(f"{label}{shown(text)} is out of range (expected {wanted})")
        return value

    parse.__name__ = "int_range"
    return parse


def memory_size(text: str) -> int:
    """A number of bytes (argparse type): ``2G``, ``512M``, ``1.5G``, ``64k`` or plain ``1000000``.

    Suffixes K, M, G, T are powers of 1024, optionally followed by ``B`` or ``iB``
    (``512MiB``); the result is a positive whole number of bytes.
    """
    m = re.fullmatch(r"([0-9]+(?:\.[0-9]*)?|\.[0-9]+)\s*(?:([KMGT])(?:i?B)?|B)?", text.strip(), re.IGNORECASE)
    if not m:
        raise argparse.ArgumentTypeError(f"'{shown(text)}' is not a size (e.g. 2G, 512M, 1.5G or a number of bytes)")
    number = float(m.group(1))
    if not number * MEMORY_UNITS[(m.group(2) or "").upper()] <= MAX_MEMORY:
        raise argparse.ArgumentTypeError(f"'{shown(text)}' is more than {MAX_MEMORY >> 50} PiB")
    value = int(number * MEMORY_UNITS[(m.group(2) or "").upper()])
    if value < 1:
        raise argparse.ArgumentTypeError(f"'{shown(text)}' is less than one byte")
    return value


def budget_arg(text: str) -> tuple[str, float]:
    """``tradeoff --budget``: METRIC=VALUE with a finite VALUE from 0 to 1."""
    from csgcheck.harness.studies.tradeoff import parse_budget

    metric, value = parse_budget(text)
    if not (math.isfinite(value) and 0 <= value <= 1):
        raise argparse.ArgumentTypeError(f"'{shown(text)}': the value must be a number from 0 to 1")
    return metric, value


#: The Dask address schemes a scheduler can be reached by from another process
#: (``inproc://`` lives inside one process; distributed/comm/registry.py).
SCHEDULER_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx")


def scheduler_arg(text: str) -> str:
    """``--scheduler ADDRESS`` (argparse type): ``[SCHEME://]HOST:PORT`` as Dask parses it
    (``distributed.comm.addressing.parse_address`` and ``parse_host_port``), with a port
    from 1 to 65535 and a scheme another process can reach."""
    from distributed.comm.addressing import parse_address, parse_host_port

    wanted = "expected [tcp://]HOST:PORT, e.g. tcp://10.0.0.5:8786"
    try:
        scheme, location = parse_address(text.strip())
        host, port = parse_host_port(location)
    except (ValueError, TypeError):
        raise argparse.ArgumentTypeError(f"'{shown(text)}' is not a scheduler address ({wanted})") from None
    if scheme not in SCHEDULER_SCHEMES:
        raise argparse.ArgumentTypeError(
            f"'{shown(text)}': a {scheme}:// scheduler cannot be reached from here ({wanted}; or "
            f"{', '.join(s + '://' for s in SCHEDULER_SCHEMES[1:])})"
        )
    if not host or not 1 <= int(port) <= 65535:
        raise argparse.ArgumentTypeError(f"'{shown(text)}': no host, or port out of 1..65535 ({wanted})")
    return text.strip()


def load_scene(spec: str) -> Scene:
    """A scene from a path or a bundled name, or an OpenSCAD model (``.scad``, ``.csg``)
    imported as meant; SceneError for bad files."""
    suffix = Path(spec).suffix.lower()
    if suffix not in ("", ".rt"):  # a bundled name or a scene file: no OpenSCAD adapter imported
        from csgcheck.harness.renderers import openscad

        if suffix in openscad.MODEL_SUFFIXES:
            return openscad.scene_and_witnesses(spec)[0]
    return scenes.resolve(spec)


def require(condition: bool, message: str) -> None:
    """Raise a UsageError (exit 2, one line) unless ``condition``."""
    if not condition:
        raise UsageError(message)


def _existing_ancestor(path: Path) -> Path:
    """``path`` or its nearest ancestor that exists (as a file, folder or anything)."""
    p = path.absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _require_writable_folder(folder: Path, option: str, shown: str) -> None:
    """A UsageError unless a file can be made in ``folder``: tried, with a file that is removed
    at once (``os.access`` says yes to root for /proc and to a read-only mount)."""
    require(folder.is_dir(), f"{option} {shown}: {folder} is not a folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=".csgcheck-probe-", dir=folder)
    except OSError as exc:
        raise UsageError(f"{option} {shown}: cannot write into {folder} ({exc.strerror})") from None
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(probe)


def check_output_file(path: str | Path, option: str) -> Path:
    """``path`` as a file a command may write: not a folder, in a folder that exists and is
    writable. A UsageError (one line, exit 2) otherwise; nothing is created."""
    p = Path(path)
    require(not p.is_dir(), f"{option} {shown(str(path))}: is a folder, expected a file name")
    try:
        images.require_replaceable(p)
    except FileExistsError as exc:
        raise UsageError(f"{option} {shown(str(path))}: is {exc.strerror}") from None
    parent = p.absolute().parent
    require(parent.exists(), f"{option} {shown(str(path))}: the folder {parent} does not exist")
    _require_writable_folder(parent, option, shown(str(path)))
    return p


def check_output_folder(path: str | Path, option: str) -> Path:
    """``path`` as a folder a command may write into (made with its parents when needed):
    an existing writable folder, or under the nearest existing ancestor, which must be a
    writable folder. A UsageError (one line, exit 2) otherwise; nothing is created."""
    p = Path(path)
    require(not (p.exists() and not p.is_dir()), f"{option} {path}: is a file, expected a folder")
    _require_writable_folder(_existing_ancestor(p), option, str(path))
    return p


def framing_aspect(scene: Scene) -> float:
    """The width of the scene's picture over its height (XRES x XPITCH : YRES x YPITCH)."""
    res = scene.resolution
    return (res.xres * res.xpitch) / (res.yres * res.ypitch)


def check_aspect(scene: Scene, size: tuple[int, int] | None, renderers, option: str = "--size") -> None:
    """A UsageError where ``size`` (None: the scene's own) stretches the scene's pixels (its
    height more than half a pixel from the width over :func:`framing_aspect`) and one of
    ``renderers`` draws square pixels only (``square_pixels``, declared by its adapter):
    it would frame another picture, whose every difference would be a false alarm."""
    if size is None:
        return
    square = [r for r in renderers if getattr(r, "square_pixels", False)]
    aspect = framing_aspect(scene)
    w, h = size
    if not square or abs(h - w / aspect) <= 0.5 or abs(w - h * aspect) <= 0.5:
        return
    res, names = scene.resolution, ", ".join(r.label for r in square)
    raise UsageError(
        f"{option} {w}x{h}: scene {scene.name} is framed {res.xres}x{res.yres} (aspect {aspect:.4g}), and {names} "
        f"draws square pixels only; give a size of that aspect (e.g. {w}x{max(1, round(w / aspect))}) or leave "
        f"{', '.join(r.name for r in square)} out of --renderers"
    )


def renderers_arg(text: str) -> list[str]:
    """``ref,pov,scad,mesh,NAME`` as a list of names (checked against the declared renderers
    by :func:`chosen_renderers`)."""
    names = [t.strip() for t in text.split(",") if t.strip()]
    if not names:
        raise argparse.ArgumentTypeError(f"'{shown(text)}' names no renderer (e.g. ref,pov,mine)")
    return names


def add_renderer_options(parser: argparse.ArgumentParser) -> None:
    """``--renderers``, ``--renderer NAME=COMMAND`` and ``--config FILE``: which renderers to
    compare, a user's own among them (csgcheck/harness/renderers/external.py)."""
    from csgcheck.harness.renderers import BUILTIN, CONFIG_NAME, OPTIONAL

    parser.add_argument(
        "--renderers",
        type=renderers_arg,
        default=None,
        help=f"comma-separated renderers: some of {','.join(BUILTIN)}, the second witnesses {','.join(OPTIONAL)} "
        f"(optional extras: pip install 'csgcheck[occt]', 'csgcheck[mitsuba]') and any declared with --renderer "
        f"or in {CONFIG_NAME} (the reference is always included; default {','.join(BUILTIN)} and every declared one)",
    )
    parser.add_argument(
        "--renderer",
        action="append",
        default=[],
        metavar="NAME[:ENC]=COMMAND",
        help="declare a renderer of your own: COMMAND with {scene} {width} {height} {out} (run without a shell), "
        "ENC the encoding of its colour.png, srgb (default) or linear; repeatable",
    )
    parser.add_argument(
        "--config", metavar="FILE", help=f"renderer declarations (TOML; default ./{CONFIG_NAME} if there is one)"
    )
    parser.add_argument(
        "--model",
        action="append",
        default=[],
        metavar="NAME:KEY=VALUE,...",
        help="what your renderer NAME models, e.g. mine:shadows=false,specular=none,reflection=0 (keys: "
        "shadows, specular, reflection, local_weight, lamps_visible, ambient, checker, samples, shaded; "
        "as [renderers.NAME.model] in the config); repeatable",
    )


def chosen_renderers(args: argparse.Namespace) -> list:
    """The renderers ``args`` names, the reference first (its --max-memory set); a UsageError
    for an unknown name or a declaration that breaks the contract."""
    from csgcheck.harness.renderers import BUILTIN, ContractError, declared, resolve

    try:
        externals = declared(args.config, args.renderer, getattr(args, "model", ()))
        names = args.renderers if args.renderers is not None else [*BUILTIN, *externals]
        return resolve(names, externals, max_memory=getattr(args, "max_memory", None))
    except ContractError as exc:
        raise UsageError(str(exc)) from None


def add_fault_option(parser: argparse.ArgumentParser, purpose: str) -> None:
    """``--fault NAME`` (repeatable): a planted fault of ``csgcheck.reference_renderer.faults``."""
    from csgcheck.reference_renderer import faults

    parser.add_argument(
        "--fault",
        action="append",
        default=[],
        choices=faults.FAULTS,
        metavar="NAME",
        help=f"plant a fault in the reference ({purpose}); repeatable",
    )


def add_precision(parser: argparse.ArgumentParser, help: str | None = None) -> None:
    """``--precision fp32|fp64`` with the render request's default."""
    from csgcheck.scenes.request import Precision, RenderRequest

    default = RenderRequest().precision.value
    parser.add_argument(
        "--precision", choices=[p.value for p in Precision], default=default, help=help or f"default {default}"
    )


def add_fail_undecided(parser: argparse.ArgumentParser) -> None:
    """``--fail-undecided``: an undecided flag (``flags.Verdict``) fails the run (exit 1)."""
    parser.add_argument(
        "--fail-undecided",
        action="store_true",
        help="exit 1 on an undecided flag too (where the renderer's precision cannot decide; default: shown and "
        "counted apart, exit 0)",
    )


def add_max_memory(parser: argparse.ArgumentParser) -> None:
    """The ``--max-memory SIZE`` option of the commands that run the reference renderer."""
    parser.add_argument(
        "--max-memory",
        type=memory_size,
        default=None,
        metavar="SIZE",
        help="most memory a reference render may take, e.g. 2G, 512M, 1.5G or bytes (default: the renderer's, "
        "half the physical memory or $CSGCHECK_MAX_MEMORY); a larger render is refused",
    )
