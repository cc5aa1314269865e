"""The scene model, the ``.RT`` reader and writer, and the bundled scene library.

>>> from csgcheck import scenes
>>> scene = scenes.load("goruntu1")
>>> scene.observer.rotate
-25.0
"""

from __future__ import annotations

from pathlib import Path

from csgcheck.scenes.camera import Camera, pixel_window
from csgcheck.scenes.errors import SceneError, SettingError
from csgcheck.scenes.model import Scene
from csgcheck.scenes.rt_reader import read, read_text
from csgcheck.scenes.rt_writer import write, write_text

LIBRARY = Path(__file__).resolve().parent
#: The project's own scenes beyond the thesis's (issue 10: scales and offsets at the tools'
#: limits, hundreds of primitives, faces on checker boundaries, tangent solids, a mirror
#: corridor, every kind under every operator), by ``tools/make_own_scenes.py``; ``make
#: report`` renders them beside the bundled ones. Tests and checks were developed on them,
#: so they are not a validation set: that is ``make validate`` (generated scenes of a seed no
#: test uses, issue 22).
OWN = LIBRARY / "own"

__all__ = [
    "Camera",
    "Scene",
    "SceneError",
    "SettingError",
    "bundled",
    "report_scenes",
    "load",
    "pixel_window",
    "read",
    "read_text",
    "resolve",
    "write",
    "write_text",
]


def bundled() -> list[str]:
    """Names of the bundled scenes (``scenes/*.rt``), sorted."""
    return sorted(p.stem for p in LIBRARY.glob("*.rt"))


def report_scenes() -> list[str]:
    """What ``csgcheck report`` renders by default: the bundled scenes by name, then the
    files of :data:`OWN`."""
    return [*bundled(), *(str(p) for p in sorted(OWN.glob("*.rt")))]


def load(name: str) -> Scene:
    """Load a bundled scene by name, e.g. ``load("goruntu1")``."""
    path = LIBRARY / f"{name}.rt"
    if not path.is_file():
        raise SceneError(f"no bundled scene '{name}', expected one of: {', '.join(bundled())}", name)
    return read(path)


def resolve(spec: str) -> Scene:
    """A scene from a command-line argument: a ``.rt`` file path, or a bundled scene's name.

    Raises
    ------
    SceneError
        For a bad or unreadable file, a directory, or an unknown name.
    """
    path = Path(spec)
    if path.suffix.lower() == ".rt" or "/" in spec or path.is_file():
        return read(spec)
    if path.is_dir() and spec not in bundled():
        raise SceneError("is a directory, expected a .rt file or a bundled scene's name", spec)
    return load(spec)
