"""A renderer of a user's own, for the tests of the hints and of ``suggest`` (csgcheck's
renderer contract, README "Put your renderer under test"): the reference's faithful
picture of a model, then altered as a renderer author's mistakes alter it.

    python altered.py SCENE WIDTH HEIGHT OUT [--model KEY=VALUE,...] [--linear-out]

``--model``: what it models (``shadows=false,specular=none``: the reference renders that
model, ``csgcheck.harness.renderers.model.RendererModel.apply``); ``lamps_visible=false``
draws no lamps (their pixels show what lies behind). ``--linear-out`` writes linear colour
into ``colour.png`` (a renderer whose author forgot the sRGB encoding). ``--unclamped``
leaves N.L unclamped in the diffuse term (a surface facing away from a lamp is darkened by
it): the reference's diffuse term of the scene with its normals turned inward (the planted
fault ``inward-normals``: max(-N.L, 0) per lamp, nothing else) is subtracted; declare it
with shadows=false,specular=none,reflection=0 (its subtraction has no shadows, specular or
mirrors). It writes ``colour.png`` (8-bit RGB) and ``ids.npy``.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np
from PIL import Image

from csgcheck import scenes
from csgcheck.harness.renderers.model import RendererModel
from csgcheck.reference_renderer import raycast
from csgcheck.scenes.request import RenderRequest, Term


def back_diffuse(scene, request: RenderRequest) -> np.ndarray:
    """The diffuse term's part an unclamped N.L adds, negated: sum over lamps of max(-N.L, 0)
    DIFRFL INTENS (tile, LOCLWGT), from the reference with inward normals and every other term off."""
    dull = tuple(dataclasses.replace(m, spcrfl=(0.0, 0.0, 0.0)) for m in scene.materials)
    env = dataclasses.replace(scene.environment, rdepth=1)
    flat = dataclasses.replace(scene, materials=dull, environment=env)
    off = request.replace(
        terms_off=frozenset({Term.SHADOWS, Term.AMBIENT, Term.LAMPS}), faults=frozenset({"inward-normals"})
    )
    return raycast.render(flat, off).colour.astype(float)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("scene")
    ap.add_argument("width", type=int)
    ap.add_argument("height", type=int)
    ap.add_argument("out")
    ap.add_argument("--model", default="")
    ap.add_argument("--linear-out", action="store_true")
    ap.add_argument("--unclamped", action="store_true")
    args = ap.parse_args(argv)
    scene = scenes.read(args.scene)
    model = RendererModel.parse(args.model)
    scene, request = model.apply(scene, RenderRequest(size=(args.width, args.height)).resolved(scene))
    result = raycast.render(scene, request)
    colour = result.colour.astype(float)
    if args.unclamped:
        colour = colour - np.where((result.ids >= 0)[..., None], back_diffuse(scene, request), 0)
    colour = np.clip(colour, 0, 1)
    if not args.linear_out:
        colour = np.where(colour <= 0.0031308, 12.92 * colour, 1.055 * colour ** (1 / 2.4) - 0.055)
    out = Path(args.out)
    Image.fromarray(np.round(colour * 255).astype(np.uint8)).save(out / "colour.png")
    np.save(out / "ids.npy", result.ids.astype(np.int32))
    return 0


if __name__ == "__main__":
    sys.exit(main())
