"""Planted faults of the harness's self-test, in one place and out of the production code.

A fault is applied one of three ways, never as a branch in the host's geometry:

- a **kernel define** (:data:`KERNEL_FAULTS`): the kernel is built with ``FAULT_*`` set;
- a **scene transform** (:data:`SCENE_FAULTS`): the reference renders a slightly wrong scene
  (every sphere larger, a box's edges swapped, a cone turned round);
- a **request transform** (:data:`REQUEST_FAULTS`): the reference renders with a wrong option
  (no CSG tolerance).

Each is a function of the scene or the request alone, applied before packing. The camera is
never transformed: the fault is in what the reference draws, not in where it looks from.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable

from csgcheck.scenes import Scene
from csgcheck.scenes.model import Box, Cone, Sphere
from csgcheck.scenes.request import RenderRequest

#: Faults set as kernel defines. The shadow and ambient faults leave out, at build time, what
#: the harness's term switches leave out at run time (:data:`csgcheck.reference_renderer.program.TERMS`).
KERNEL_FAULTS = {
    "swap-union-intersection": "FAULT_SWAP_UNION_INTER",
    "no-difference-flip": "FAULT_NO_DIFF_FLIP",
    "inward-normals": "FAULT_INWARD_NORMALS",
    "camera-shift": "FAULT_CAMERA_SHIFT",
    "no-shadows": "NO_SHADOWS",
    "no-offset": "FAULT_NO_OFFSET",
    "gloss-plus-one": "FAULT_GLOSS_PLUS_ONE",
    "no-ambient": "NO_AMBIENT",
    "checker-parity": "FAULT_CHECKER_PARITY",
    "naive-sphere": "FAULT_NAIVE_SPHERE",
    "specular-cut-low": "FAULT_CUT_LOW",
    "specular-cut-high": "FAULT_CUT_HIGH",
    "lamp-grey": "FAULT_LAMP_GREY",
    "rdepth-three": "FAULT_RDEPTH_THREE",
    "flength-default": "FAULT_FLENGTH_DEFAULT",
    "shadow-past-lamp": "FAULT_SHADOW_PAST_LAMP",
    "checker-size": "FAULT_CHECKER_SIZE",
    "cone-exit-surface": "FAULT_CONE_EXIT",
    # the edge-moving faults (issue 22): a shadow's or a reflection's edge moved on screen by
    # one or two pixels, nothing else changed (shade.cl, reflect.cl)
    "shadow-edge-1px": "FAULT_SHADOW_SHIFT=1.0",
    "shadow-edge-2px": "FAULT_SHADOW_SHIFT=2.0",
    "reflection-edge-1px": "FAULT_REFLECT_SHIFT=1.0",
    "reflection-edge-2px": "FAULT_REFLECT_SHIFT=2.0",
}

#: How much larger the ``sphere-larger`` fault draws every sphere (issue 10: a sphere 1 %
#: too large moved 4 % of the edge band, under the band's limit, and passed).
SPHERE_GROWTH = 1.01


def _each(scene: Scene, kind: type, change: Callable) -> Scene:
    prims = tuple(change(p) if isinstance(p, kind) else p for p in scene.primitives)
    return dataclasses.replace(scene, primitives=prims)


def sphere_larger(scene: Scene) -> Scene:
    """Every sphere's radius 1 % larger."""
    return _each(scene, Sphere, lambda p: dataclasses.replace(p, radius=p.radius * SPHERE_GROWTH))


def _swap_box_lengths(p: Box) -> Box:
    n2 = sum(c * c for c in p.v2) ** 0.5
    n3 = sum(c * c for c in p.v3) ** 0.5
    v2 = tuple(c * (n3 / n2) for c in p.v2)
    v3 = tuple(c * (n2 / n3) for c in p.v3)
    return dataclasses.replace(p, v2=v2, v3=v3)


def box_v2_v3_swap(scene: Scene) -> Scene:
    """Every box's edge lengths V2 and V3 swapped, their directions kept."""
    return _each(scene, Box, _swap_box_lengths)


def _turn_cone(p: Cone) -> Cone:
    return dataclasses.replace(p, loc=p.base_centre, direct=tuple(-c for c in p.direct))


def cone_apex_base_swap(scene: Scene) -> Scene:
    """Every cone's apex and base centre swapped (it points the other way, base at LOC)."""
    return _each(scene, Cone, _turn_cone)


SCENE_FAULTS: dict[str, Callable[[Scene], Scene]] = {
    "cone-apex-base-swap": cone_apex_base_swap,
    "box-v2-v3-swap": box_v2_v3_swap,
    "sphere-larger": sphere_larger,
}

#: Faults that change the request the reference renders with.
REQUEST_FAULTS: dict[str, Callable[[RenderRequest], RenderRequest]] = {
    "csg-tolerance-zero": lambda r: r.replace(csg_tolerance=0.0),
}

#: Every fault, in the order the self-test reports them.
FAULTS = (*KERNEL_FAULTS, *SCENE_FAULTS, *REQUEST_FAULTS)

#: Faults of the harness's blind spots (issue 10): each passed the harness before it was
#: closed. The specular cut at 0.45 or 0.75 instead of the thesis's 0.6; a sphere 1 %
#: too large (edges moved less than the edge band's share reveals); and one fault in
#: each feature no thesis scene has: coloured lamps drawn grey, reflection stopped at
#: depth 3 (RDEPTH 4), FLENGTH taken as 3.5, shadow feelers that look past the lamp (a
#: solid beyond a lamp close to it), the checker's cubes twice 1/TILE, and a cone's exit
#: surface misnamed (seen only where a cone is the right operand of a difference).
BLIND_SPOT_FAULTS = (
    "specular-cut-low",
    "specular-cut-high",
    "sphere-larger",
    "lamp-grey",
    "rdepth-three",
    "flength-default",
    "shadow-past-lamp",
    "checker-size",
    "cone-exit-surface",
)
#: Faults that move a shadow's or a reflection's edge by one or two pixels and change
#: nothing else (issue 22): what an explanation resting on the light-path band alone hid.
EDGE_FAULTS = ("shadow-edge-1px", "shadow-edge-2px", "reflection-edge-1px", "reflection-edge-2px")
#: The twelve faults of the harness's self-test (naive-sphere belongs to the stability study).
SELF_TEST_FAULTS = (
    *(f for f in KERNEL_FAULTS if f != "naive-sphere" and f not in BLIND_SPOT_FAULTS and f not in EDGE_FAULTS),
    "cone-apex-base-swap",
    "box-v2-v3-swap",
    "csg-tolerance-zero",
)


class UnknownFaultError(ValueError):
    """A fault name that is not one of :data:`FAULTS`."""


def check(faults: Iterable[str]) -> None:
    """Raise :class:`UnknownFaultError` for the first name not in :data:`FAULTS`."""
    unknown = sorted(set(faults) - set(FAULTS))
    if unknown:
        raise UnknownFaultError(f"unknown fault {unknown[0]!r}, expected one of {', '.join(FAULTS)}")


def apply(scene: Scene, request: RenderRequest) -> tuple[Scene, RenderRequest]:
    """``scene`` and ``request`` with the scene and request faults of ``request.faults``
    applied (the kernel faults are left to :func:`kernel_defines`)."""
    check(request.faults)
    for fault in sorted(request.faults):
        if fault in SCENE_FAULTS:
            scene = SCENE_FAULTS[fault](scene)
        if fault in REQUEST_FAULTS:
            request = REQUEST_FAULTS[fault](request)
    return scene, request


def kernel_defines(faults: Iterable[str]) -> dict[str, str]:
    """The kernel defines of the kernel faults among ``faults``."""
    out = {}
    for fault in faults:
        if fault in KERNEL_FAULTS:
            name, _, value = KERNEL_FAULTS[fault].partition("=")
            out[name] = value or "1"
    return out
