"""Running the real POV-Ray and OpenSCAD from Python: timeouts, parsed timings, and
every failure raised as a ToolError naming the tool, the scene and its stderr tail.

Each tool runs in a process group of its own (a new session), and the whole group is
ended when the run times out or is interrupted (KeyboardInterrupt, or the CLI's SIGTERM
handler), so that neither the tool nor anything it started (``xvfb-run``'s Xvfb, a child a
tool forked) outlives the run. Every output is checked (format, bit depth, size, and for
OpenSCAD's preview that it is not blank) before anyone reads its pixels.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import signal
import subprocess
import tempfile
import threading
import time
from dataclasses import dataclass
from io import BytesIO
from pathlib import Path

import numpy as np

from scenes import images

#: Debian packages that provide each tool.
PACKAGES = {"povray": "povray", "openscad": "openscad", "xvfb-run": "xvfb (and xauth)"}
#: Seconds before a tool run is abandoned (``$CSGCHECK_TOOL_TIMEOUT`` overrides).
DEFAULT_TIMEOUT = float(os.environ.get("CSGCHECK_TOOL_TIMEOUT", "300"))
#: Seconds a tool's process group gets between SIGTERM and SIGKILL.
KILL_GRACE = 1.0
#: Longest wait for a tool without going back to Python: a signal that reached another
#: thread (PoCL's) is acted on within this time, not at the end of the run.
POLL_SECONDS = 0.25


class ToolError(RuntimeError):
    """A tool failed: ``tool``, ``scene`` and the tail of its stderr."""

    def __init__(self, tool: str, scene: str, message: str, stderr: str = ""):
        self.tool, self.scene, self.stderr = tool, scene, stderr
        tail = "\n".join(stderr.strip().splitlines()[-8:])
        super().__init__(f"{tool} failed on {scene}: {message}" + (f"\n{tail}" if tail else ""))


class ToolMissingError(ToolError):
    """The tool is not installed: the message names the Debian package."""


@dataclass
class ToolRun:
    """A finished tool run: its output image and timings."""

    image: np.ndarray
    wall_seconds: float
    trace_seconds: float | None
    stderr: str
    command: list[str]


def find(tool: str) -> str:
    """Absolute path of ``tool`` (``$CSGCHECK_POVRAY`` / ``$CSGCHECK_OPENSCAD`` override)."""
    override = os.environ.get(f"CSGCHECK_{tool.upper().replace('-', '_')}")
    path = override or shutil.which(tool)
    if not path:
        raise ToolMissingError(tool, "-", f"'{tool}' is not installed; install the Debian package {PACKAGES[tool]}")
    return path


def _group_alive(pgid: int) -> bool:
    """Whether a process other than a zombie is left in process group ``pgid``.

    Zombies are left out (read from ``/proc`` where there is one): a container's init
    may never reap the orphans, and they hold nothing.
    """
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # pragma: no cover - a member changed its credentials
        return True
    if not Path("/proc/self/stat").is_file():  # pragma: no cover - not Linux
        return True
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:  # it has just gone
            continue
        state, _, group = text[text.rindex(")") + 2 :].split()[:3]
        if state != "Z" and int(group) == pgid:
            return True
    return False


def _signal_group(pgid: int, sig: signal.Signals) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(pgid, sig)


def end_group(proc: subprocess.Popen, grace: float = KILL_GRACE) -> None:
    """End ``proc`` and every process of its group: SIGTERM, then SIGKILL after ``grace``
    seconds for what is left; ``proc`` is reaped.

    ``proc`` must have been started with ``start_new_session=True`` (its pid is its group's id).
    An interruption while waiting still sends the SIGKILL.
    """
    pgid = proc.pid
    _signal_group(pgid, signal.SIGTERM)
    try:
        deadline = time.monotonic() + grace
        while time.monotonic() < deadline:
            if proc.poll() is not None and not _group_alive(pgid):
                return
            time.sleep(0.02)
    finally:
        if proc.poll() is None or _group_alive(pgid):
            _signal_group(pgid, signal.SIGKILL)
            proc.wait()


def _tool_env(tmp: str) -> dict[str, str]:
    """The tool's environment: temporary files (``xvfb-run``'s auth folder among them) go into
    the run's own temporary folder, which is removed even when the tool is killed."""
    return {**os.environ, "TMPDIR": tmp}


class _StartGuard:
    """While a thread starts a tool, a stop signal's exception is held back until the tool's
    process group is known and can be ended: raised inside ``Popen()`` it would leave the
    tool running with nobody to end it."""

    def __init__(self):
        self.thread: int | None = None
        self.pending: BaseException | None = None

    def enter(self) -> None:
        self.thread, self.pending = threading.get_ident(), None

    def leave(self) -> None:
        """Stop holding back; raise what was held back, if anything."""
        pending, self.thread, self.pending = self.pending, None, None
        if pending is not None:
            raise pending


_START = _StartGuard()


def hold_back(exc: BaseException) -> bool:
    """For signal handlers: True when ``exc`` (KeyboardInterrupt, a termination) should not be
    raised now because this thread is starting a tool; it is raised as soon as the tool can be
    ended. False: raise it now."""
    if _START.thread == threading.get_ident():
        _START.pending = _START.pending or exc
        return True
    return False


def _start(cmd: list[str], tool: str, scene: str, cwd: str) -> subprocess.Popen:
    """``cmd`` started in a session of its own, stop signals held back (see :func:`hold_back`);
    the caller must call ``_START.leave()`` inside the block that ends the process group."""
    _START.enter()
    try:
        return subprocess.Popen(
            cmd,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            errors="replace",
            cwd=cwd,
            env=_tool_env(cwd),
            start_new_session=True,
        )
    except OSError as exc:
        _START.leave()  # a stop held back goes first
        raise ToolMissingError(
            tool, scene, f"cannot run {cmd[0]} ({exc.strerror}); install the Debian package {PACKAGES[tool]}"
        ) from None
    except BaseException:
        _START.thread = None
        raise


def _run(cmd: list[str], tool: str, scene: str, timeout: float, cwd: str) -> tuple[subprocess.CompletedProcess, float]:
    """Run ``cmd`` in ``cwd`` in its own session; a ToolError when it cannot start or times out.

    Whatever way the run ends (finished, timed out, interrupted), no process of its group
    is left behind.
    """
    t0 = time.perf_counter()
    proc = _start(cmd, tool, scene, cwd)
    try:
        _START.leave()
        stdout, stderr = _communicate(proc, timeout)
    except subprocess.TimeoutExpired:
        end_group(proc)
        stdout, stderr = _leftover_output(proc)
        raise ToolError(tool, scene, f"timed out after {timeout:g} s", stderr) from None
    except BaseException:  # KeyboardInterrupt, the CLI's Terminated: end the tool, then go on
        end_group(proc)
        raise
    if _group_alive(proc.pid):  # the tool has finished; what it started may still be ending
        end_group(proc)  # (xvfb-run does not wait for its Xvfb, which removes its lock file)
    return subprocess.CompletedProcess(cmd, proc.returncode, stdout, stderr), time.perf_counter() - t0


def _communicate(proc: subprocess.Popen, timeout: float) -> tuple[str, str]:
    """``proc.communicate(timeout=timeout)`` in slices of :data:`POLL_SECONDS` (no output is
    lost between them), so that Python handles pending signals while it waits."""
    deadline = time.monotonic() + timeout
    while True:
        left = deadline - time.monotonic()
        try:
            return proc.communicate(timeout=max(0.0, min(POLL_SECONDS, left)))
        except subprocess.TimeoutExpired:
            if left <= POLL_SECONDS:
                raise


def _leftover_output(proc: subprocess.Popen) -> tuple[str, str]:
    """What a killed tool wrote before it was killed (empty if a pipe stays open)."""
    try:
        return proc.communicate(timeout=KILL_GRACE)
    except subprocess.TimeoutExpired:  # a process outside the group holds the pipe
        for pipe in (proc.stdout, proc.stderr):
            if pipe is not None:
                pipe.close()
        return "", ""


_TRACE = re.compile(r"Trace Time:.*\(\s*([0-9.]+) seconds\)")


def trace_seconds(stderr: str) -> float | None:
    """POV-Ray's own trace time from its statistics (``Trace Time: ... (4.149 seconds)``)."""
    m = _TRACE.search(stderr)
    return float(m.group(1)) if m else None


def run_povray(
    source: str,
    size: tuple[int, int],
    scene: str = "scene",
    antialias: str | None = None,
    threads: int = 2,
    timeout: float = DEFAULT_TIMEOUT,
) -> ToolRun:
    """Render SDL ``source`` at ``size`` to a linear 16-bit image (``+FP16``, no gamma).

    ``antialias`` is POV's ``+A`` threshold (e.g. ``"0.3"``, with ``+AM2 +R3 -J``) or None.
    """
    exe = find("povray")
    with tempfile.TemporaryDirectory(prefix="csgcheck-pov-") as tmp:
        Path(tmp, "scene.pov").write_text(source)
        aa = ["-A"] if antialias is None else [f"+A{antialias}", "+AM2", "+R3", "-J"]
        cmd = [
            exe,
            "-D",
            f"+W{size[0]}",
            f"+H{size[1]}",
            *aa,
            "+FP16",
            "File_Gamma=1.0",
            f"+WT{threads}",
            "+Oout.ppm",
            "+Iscene.pov",
        ]
        proc, wall = _run(cmd, "povray", scene, timeout, tmp)
        out = Path(tmp, "out.ppm")
        if proc.returncode != 0 or not out.is_file():
            raise ToolError("povray", scene, f"exit code {proc.returncode}", proc.stderr)
        img = povray_image(out.read_bytes(), size, scene, proc.stderr)
    return ToolRun(img, wall, trace_seconds(proc.stderr), proc.stderr, cmd)


def _check_size(tool: str, scene: str, width: int, height: int, size: tuple[int, int] | None, stderr: str) -> None:
    if size is not None and (width, height) != tuple(size):
        raise ToolError(tool, scene, f"output is {width}x{height}, expected {size[0]}x{size[1]}", stderr)


def povray_image(data: bytes, size: tuple[int, int] | None, scene: str = "scene", stderr: str = "") -> np.ndarray:
    """POV-Ray's ``+FP16`` output checked and decoded: an ``(H, W, 3)`` uint16 array.

    Raises ToolError unless ``data`` is a whole binary PPM with 16 bits per sample
    (maxval 65535: what ``+FP16`` asks for) of ``size`` (width, height; None: any).
    A blank picture is not refused: a scene may show nothing.
    """
    try:
        img, maxval = images.decode_ppm(data, "output")
    except images.PngError as exc:
        raise ToolError("povray", scene, f"unreadable output ({exc})", stderr) from None
    if maxval != 65535:
        raise ToolError(
            "povray", scene, f"output has maxval {maxval} (bit depth {maxval.bit_length()}), expected 16-bit", stderr
        )
    _check_size("povray", scene, img.shape[1], img.shape[0], size, stderr)
    return img


def openscad_image(data: bytes, size: tuple[int, int] | None, scene: str = "scene", stderr: str = "") -> np.ndarray:
    """OpenSCAD's preview checked and decoded: an ``(H, W, 3)`` uint8 RGB array.

    Raises ToolError unless ``data`` is a whole, uncorrupted 8-bit RGB or RGBA PNG of
    ``size`` (width, height; None: any) with more than one colour (OpenSCAD writes a blank
    picture with exit code 0 when it has nothing to show).
    """
    from PIL import Image

    try:
        head = images.header(data)
    except images.PngError as exc:
        raise ToolError("openscad", scene, f"unreadable output ({exc})", stderr) from None
    if head.depth != 8 or head.colour not in (2, 6):
        raise ToolError(
            "openscad",
            scene,
            f"output PNG has bit depth {head.depth}, colour type {head.colour}; expected 8-bit RGB or RGBA",
            stderr,
        )
    _check_size("openscad", scene, head.width, head.height, size, stderr)
    try:
        with Image.open(BytesIO(data), formats=["PNG"]) as im:
            im.load()
            img = np.asarray(im.convert("RGB"))
    except (OSError, ValueError, SyntaxError, EOFError) as exc:  # what Pillow raises for a broken file
        raise ToolError("openscad", scene, f"unreadable output PNG ({exc})", stderr) from None
    if np.all(img == img[0, 0]):
        raise ToolError("openscad", scene, "blank image (one colour everywhere) with exit code 0", stderr)
    return img


def _check_mesh(data: bytes, suffix: str, scene: str, stderr: str) -> None:
    """An STL (ASCII or binary) or OFF export that is whole, as far as its framing tells."""
    if suffix == ".stl":
        if data.lstrip().startswith(b"solid") and b"endsolid" in data[-1024:]:
            return
        if len(data) >= 84 and len(data) == 84 + 50 * int.from_bytes(data[80:84], "little"):
            return
        raise ToolError("openscad", scene, f"output is not a whole STL file ({len(data)} bytes)", stderr)
    if suffix == ".off" and not data.lstrip().startswith(b"OFF"):
        raise ToolError("openscad", scene, "output is not an OFF file", stderr)


def _version(tool: str, label: str, pattern: str) -> str:
    try:
        exe = find(tool)
    except ToolMissingError:
        return f"{label} missing"
    with tempfile.TemporaryDirectory(prefix="csgcheck-version-") as tmp:
        try:
            proc, _ = _run([exe, "--version"], tool, "--version", min(10.0, DEFAULT_TIMEOUT), tmp)
        except ToolError:
            return f"{label} (did not answer --version)"
    m = re.search(pattern, proc.stdout + proc.stderr)
    return f"{label} {m.group(1)}" if m else f"{label} (unknown version)"


def povray_version() -> str:
    """``POV-Ray 3.7.0.10`` or similar (``missing``, or a note when it does not answer)."""
    return _version("povray", "POV-Ray", r"POV-Ray\s+([0-9.]+\S*)")


def openscad_version() -> str:
    """``OpenSCAD 2021.01`` or similar."""
    return _version("openscad", "OpenSCAD", r"version\s+(\S+)")


def run_openscad(
    source: str,
    output: str,
    scene: str = "scene",
    args: list[str] | None = None,
    timeout: float = DEFAULT_TIMEOUT,
) -> tuple[bytes, float, str]:
    """Run OpenSCAD on ``source`` writing ``output`` (its suffix picks the format: .png
    preview under ``xvfb-run``, .stl/.off export); returns (bytes, wall seconds, stderr).

    Raises ToolError on a non-zero exit, a missing or empty file, an ``ERROR:`` or
    ``WARNING:`` about an empty top-level object, and an output that is not what was asked
    for: a PNG that is not a whole 8-bit RGB(A) picture of the ``--imgsize`` in ``args``, or
    a blank (one-colour) one, which OpenSCAD also produces with exit code 0
    (:func:`openscad_image`); an STL or OFF that is cut short.
    """
    exe = find("openscad")
    suffix = Path(output).suffix.lower()
    with tempfile.TemporaryDirectory(prefix="csgcheck-scad-") as tmp:
        Path(tmp, "scene.scad").write_text(source)
        cmd = [exe, "-o", f"out{suffix}", *(args or []), "scene.scad"]
        if suffix == ".png":
            cmd = [find("xvfb-run"), "-a", "-s", "-screen 0 1024x768x24", *cmd]
        proc, wall = _run(cmd, "openscad", scene, timeout, tmp)
        out = Path(tmp, f"out{suffix}")
        if proc.returncode != 0:
            raise ToolError("openscad", scene, f"exit code {proc.returncode}", proc.stderr)
        if not out.is_file() or out.stat().st_size == 0:
            raise ToolError("openscad", scene, "no output file (or an empty one)", proc.stderr)
        if re.search(
            r"^(ERROR:|WARNING: (No top level geometry|Current top level object is empty))", proc.stderr, re.M
        ):
            raise ToolError("openscad", scene, "empty result", proc.stderr)
        data = out.read_bytes()
    if suffix == ".png":
        openscad_image(data, _imgsize(args or []), scene, proc.stderr)
    else:
        _check_mesh(data, suffix, scene, proc.stderr)
    return data, wall, proc.stderr


def _imgsize(args: list[str]) -> tuple[int, int] | None:
    """The (width, height) of an ``--imgsize=W,H`` argument, if any."""
    for a in args:
        m = re.fullmatch(r"--imgsize=(\d+),(\d+)", a)
        if m:
            return int(m.group(1)), int(m.group(2))
    return None
