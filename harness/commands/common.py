"""Argument helpers shared by the subcommands."""

from __future__ import annotations

import argparse
import re

import scenes
from scenes import Scene

from ..errors import UsageError


def size_arg(text: str) -> tuple[int, int]:
    """``WxH`` as a pair of positive ints (argparse type)."""
    m = re.fullmatch(r"(\d+)[xX](\d+)", text)
    if not m or not 1 <= int(m.group(1)) <= 16384 or not 1 <= int(m.group(2)) <= 16384:
        raise argparse.ArgumentTypeError(f"'{text}' is not WxH with 1 <= W, H <= 16384 (e.g. 640x400)")
    return int(m.group(1)), int(m.group(2))


def load_scene(spec: str) -> Scene:
    """A scene from a path or a bundled name; SceneError for bad files."""
    return scenes.resolve(spec)


def require(condition: bool, message: str) -> None:
    """Raise a UsageError (exit 2, one line) unless ``condition``."""
    if not condition:
        raise UsageError(message)


def renderers_arg(text: str) -> list[str]:
    """``ref,pov,scad,mesh`` (a subset; the reference is always included)."""
    from ..renderers import RENDERERS

    names = [t.strip() for t in text.split(",") if t.strip()]
    bad = [n for n in names if n not in RENDERERS]
    if bad:
        raise argparse.ArgumentTypeError(f"unknown renderer '{bad[0]}', expected some of {','.join(RENDERERS)}")
    return ["ref", *[n for n in names if n != "ref"]]
