"""Running the real POV-Ray and OpenSCAD from Python: timeouts, parsed timings, and
every failure raised as a ToolError naming the tool, the scene and its stderr tail."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from scenes import images

#: Debian packages that provide each tool.
PACKAGES = {"povray": "povray", "openscad": "openscad", "xvfb-run": "xvfb (and xauth)"}
#: Seconds before a tool run is abandoned (``$CSGCHECK_TOOL_TIMEOUT`` overrides).
DEFAULT_TIMEOUT = float(os.environ.get("CSGCHECK_TOOL_TIMEOUT", "300"))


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


def _run(cmd: list[str], tool: str, scene: str, timeout: float, cwd: str) -> tuple[subprocess.CompletedProcess, float]:
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=cwd, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired as exc:
        err = exc.stderr.decode(errors="replace") if isinstance(exc.stderr, bytes) else (exc.stderr or "")
        raise ToolError(tool, scene, f"timed out after {timeout:g} s", err) from None
    except OSError as exc:
        raise ToolMissingError(
            tool, scene, f"cannot run {cmd[0]} ({exc.strerror}); install the Debian package {PACKAGES[tool]}"
        ) from None
    return proc, time.perf_counter() - t0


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
        try:
            img = images.read_ppm(out)
        except ValueError as exc:
            raise ToolError("povray", scene, f"unreadable output ({exc})", proc.stderr) from None
    if img.shape[:2] != (size[1], size[0]):
        raise ToolError("povray", scene, f"output is {img.shape[1]}x{img.shape[0]}, expected {size[0]}x{size[1]}")
    return ToolRun(img, wall, trace_seconds(proc.stderr), proc.stderr, cmd)


def _version(tool: str, label: str, pattern: str) -> str:
    try:
        proc = subprocess.run(
            [find(tool), "--version"], capture_output=True, text=True, timeout=min(10.0, DEFAULT_TIMEOUT)
        )
    except ToolMissingError:
        return f"{label} missing"
    except (subprocess.SubprocessError, OSError):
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
    ``WARNING:`` about an empty top-level object, and a blank (one-colour) PNG, which
    OpenSCAD also produces with exit code 0.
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
        from io import BytesIO

        from PIL import Image

        img = np.asarray(Image.open(BytesIO(data)).convert("RGB"))
        if np.all(img == img[0, 0]):
            raise ToolError("openscad", scene, "blank image (one colour everywhere) with exit code 0", proc.stderr)
    return data, wall, proc.stderr
