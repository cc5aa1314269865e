"""``.RT`` scene to POV-Ray 3.7 SDL: the same CSG tree, exact primitives, the camera
pixel-exact, the thesis shading expressed exactly where POV-Ray can (docs/povray.md).

Modes: ``shaded`` (the thesis shading with ``--specular blinn``; the 0.6 cut is the one
deviation listed) and ``id`` (flat emission colour per primitive, no lights: pixel
value ``index + 1`` spread over R, G, B; 0 is background, ``LAMP_ID - k`` lamp k).

Shading (one lamp term per light, LOCLWGT folded into every term): four texture layers
per primitive, bottom to top,

1. the specular: black opaque pigment, ``specular 4``, ``roughness 1/GLOSS``;
2. a filter-only layer ``rgbf <SPCRFL * LOCLWGT, 1>`` that tints what is below by SPCRFL;
3. the diffuse: ``(DIFRFL * LOCLWGT * tile) transmit 0.5``, ``diffuse 4``;
4. the ambient: ``(AMBRFL * LOCLWGT * tile) transmit 0.5``, ``ambient 2``, with the
   mirror term ``reflection REFLWGT`` (not scaled by the layer opacity: measured).

Each layer's terms are scaled by its opacity and by ``rgb * filter + transmit`` of the
layers above, so the factors 2 and 4 undo the two half-transmitting layers; the result
is ``LOCLWGT * (AMB * AMBRFL * tile + sum (N.L) DIFRFL tile I + sum (N.H)^GLOSS SPCRFL I)
+ REFLWGT * traced``, Blinn's specular without the cut.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from csgcheck.scenes import Scene, csg, transform
from csgcheck.scenes.ids import BACKGROUND, LAMP
from csgcheck.scenes.model import Box, Cone, Cylinder, Ground, Material, Plane, Polygon, Primitive, Sphere
from csgcheck.translators.escape import comment_text, number, vector

MODES = ("shaded", "id")
#: ID-mode value of lamp k is LAMP_ID - k (primitives use index + 1, background 0).
LAMP_ID = (1 << 24) - 1
#: POV-Ray drops sphere, plane and cone hits beyond this distance (povray.md).
POV_MAX_DISTANCE = 1e7
#: A GLOSS of 0 (constant specular) is written as this tiny roughness exponent.
ROUGHNESS_FOR_ZERO_GLOSS = 1e10


@dataclass
class Translation:
    """Generated source and what it could not express."""

    text: str
    mode: str
    deviations: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def id_colour(value: int) -> tuple[float, float, float]:
    """The emission colour whose 8-bit pixel is ``value`` spread over R, G, B."""
    return ((value & 255) / 255.0, ((value >> 8) & 255) / 255.0, (value >> 16) / 255.0)


def decode_ids(rgb) -> object:
    """Primitive indices from an ID-mode image ``(H, W, 3)`` uint8: -1 background, -2 lamps."""
    import numpy as np

    v = rgb[..., 0].astype(np.int64) | (rgb[..., 1].astype(np.int64) << 8) | (rgb[..., 2].astype(np.int64) << 16)
    out = v - 1
    out[v == 0] = BACKGROUND
    out[v > LAMP_ID - 4096] = LAMP
    return out.astype(np.int32)


def effective_depth(scene: Scene) -> int:
    """RDEPTH cut where the ray weight ``MAXWGT * REFLWGT^(k-1)`` first falls below MINWGT in
    every channel: POV-Ray's ``max_trace_level`` for the same ray tree."""
    env = scene.environment
    for depth in range(1, env.rdepth + 1):
        weight = [env.maxwgt[c] * env.reflwgt[c] ** (depth - 1) for c in range(3)]
        if depth == env.rdepth or all(weight[c] < env.minwgt[c] for c in range(3)):
            return depth
    return env.rdepth


def _mul(a, b) -> tuple[float, float, float]:
    return tuple(a[k] * b[k] for k in range(3))  # type: ignore[return-value]


def shaded_texture(scene: Scene, material: Material) -> str:
    """The four-layer texture of a material (see the module docstring)."""
    env = scene.environment
    lw = env.loclwgt
    gloss = material.gloss
    roughness = 1.0 / gloss if gloss > 0 else ROUGHNESS_FOR_ZERO_GLOSS
    refl = env.reflwgt  # reflection is not scaled by the layer opacity (measured)
    spec = _mul(material.spcrfl, lw)

    def half(rgb) -> str:
        # rgbt <r, g, b, 0.5>
        return f"rgbt <{', '.join(number(x) for x in rgb)}, 0.5>"

    def layered(base) -> str:
        if material.check is None:
            return f"pigment {{ color {half(_mul(base, lw))} }}"
        c = material.check
        return (
            f"pigment {{ checker color {half(_mul(_mul(base, c.tile1), lw))}, "
            f"color {half(_mul(_mul(base, c.tile2), lw))} scale {number(1.0 / c.tile)} }}"
        )

    reflection = f" reflection {{ rgb {vector(refl)} }}" if effective_depth(scene) > 1 else ""
    return "\n".join(
        [
            "    texture { pigment { rgb 0 } "
            f"finish {{ ambient 0 diffuse 0 specular 4 roughness {number(roughness)} }} }}",
            f"    texture {{ pigment {{ rgbf <{', '.join(number(x) for x in spec)}, 1> }} "
            "finish { ambient 0 diffuse 0 } }",
            f"    texture {{ {layered(material.difrfl)} finish {{ ambient 0 diffuse 4 }} }}",
            f"    texture {{ {layered(material.ambrfl)} finish {{ ambient 2 diffuse 0{reflection} }} }}",
        ]
    )


def id_texture(value: int) -> str:
    """Flat emission colour naming ``value`` (ID mode)."""
    colour = vector(id_colour(value))
    return f"    texture {{ pigment {{ rgb {colour} }} finish {{ ambient 0 diffuse 0 emission 1 }} }}"


def _shape(p: Primitive) -> str:
    """The exact POV-Ray shape (without texture) of a primitive."""
    if isinstance(p, Sphere):
        return f"sphere {{ {vector(p.loc)}, {number(p.radius)}"
    if isinstance(p, Box):
        m = [*p.v1, *p.v2, *p.v3, *p.loc]
        return f"box {{ <0, 0, 0>, <1, 1, 1> matrix <{', '.join(number(x) for x in m)}>"
    if isinstance(p, Cylinder):
        a = p.axis
        top = tuple(p.loc[k] + p.height * a[k] for k in range(3))
        return f"cylinder {{ {vector(p.loc)}, {vector(top)}, {number(p.radius)}"
    if isinstance(p, Cone):
        return f"cone {{ {vector(p.base_centre)}, {number(p.radius)}, {vector(p.loc)}, 0"
    if isinstance(p, Ground):
        return "plane { <0, 0, 1>, 0"
    if isinstance(p, Plane):
        return f"plane {{ {vector(p.normal)}, {number(-p.offset)}"
    if isinstance(p, Polygon):
        pts = [*p.vertices, p.vertices[0]]
        return f"polygon {{ {len(pts)}, " + ", ".join(vector(v) for v in pts)
    raise TypeError(f"unknown primitive {p!r}")


def _camera(scene: Scene) -> str:
    """POV-Ray's camera from the ``.RT`` values by its own route (POV-Ray's transforms, not
    ``scenes.Camera``: a fault there cannot hide in both pictures). Looking along +y with z
    up, the image plane FLENGTH ahead, 2 high and ``2 XRES XPITCH / (YRES YPITCH)`` wide
    (thesis.md §5; right = forward x up keeps the world right-handed, povray.md), then
    tilted down by TILT about x, turned by ROTATE about z (towards -x for negative values)
    and moved to OBSPOS."""
    obs, res = scene.observer, scene.resolution
    width = 2.0 * (res.xres * res.xpitch) / (res.yres * res.ypitch)
    return (
        "camera {\n  perspective\n  location <0, 0, 0>\n"
        f"  direction <0, {number(obs.flength)}, 0>\n  right <{number(width)}, 0, 0>\n  up <0, 0, 2>\n"
        f"  rotate <{number(-obs.tilt)}, 0, 0>\n  rotate <0, 0, {number(-obs.rotate)}>\n"
        f"  translate {vector(obs.obspos)}\n}}"
    )


def _deviations(scene: Scene, mode: str) -> list[str]:
    out: list[str] = []
    if mode != "shaded":
        return out
    if scene.lamps and any(max(m.spcrfl) > 0 for m in scene.materials):
        worst = max(
            max(m.spcrfl[c] * lp.intens[c] * scene.environment.loclwgt[c] for c in range(3)) * 0.6**m.gloss
            for m in scene.materials
            for lp in scene.lamps
        )
        out.append(
            "specular-cut: the thesis cuts the specular at N.H <= 0.6; POV-Ray adds Blinn's specular "
            f"wherever N.H > 0 (largest difference SPCRFL*INTENS*LOCLWGT*0.6^GLOSS = {worst:.4g}); "
            "compare with the reference at --specular blinn"
        )
    if any(m.gloss == 0 and max(m.spcrfl) > 0 for m in scene.materials):
        out.append(f"gloss-zero: GLOSS 0 is written as roughness {ROUGHNESS_FOR_ZERO_GLOSS:g} (N.H)^1e-10, not 1")
    import numpy as np

    from csgcheck.scenes.inside import inside_scene

    for k, lp in enumerate(scene.lamps):
        if inside_scene(scene, np.array([lp.loc]))[0]:
            out.append(f"lamp-inside-solid: lamp {k} sits inside a solid; POV-Ray's light shines from there")
    return out


def eye_inside(scene: Scene) -> bool:
    """Whether the eye lies inside a top-level solid: then rays run inside solids, where a
    POV-Ray ``union`` shows its children's inner surfaces (source/backend/shape/csg.cpp
    CSGUnion::All_Intersections keeps every child's hits) and ``merge`` does not (CSGMerge::
    All_Intersections drops the hits inside another child), as the thesis's union of spans
    (Table 5.1) does not show them. From outside every solid no ray meets an inner surface,
    so ``union`` (faster) is written there."""
    import numpy as np

    from csgcheck.scenes.inside import inside_scene

    return bool(inside_scene(scene, np.array([scene.observer.obspos], float))[0])


def _notes(scene: Scene, yres: int) -> list[str]:
    notes = []
    if eye_inside(scene):
        notes.append(
            "eye-inside-solid: the eye lies inside a solid, so unions are written as merge (no inner surfaces)"
        )
    if any(isinstance(p, (Ground, Plane)) for p in scene.primitives):
        obs = scene.observer
        height = abs(obs.obspos[2]) if any(isinstance(p, Ground) for p in scene.primitives) else 1.0
        px = math.atan(height / POV_MAX_DISTANCE) * yres / (2 * math.atan(1.0 / obs.flength))
        notes.append(f"plane hits beyond {POV_MAX_DISTANCE:g} are dropped by POV-Ray: the horizon band is {px:.3g} px")
    return notes


def translate(
    scene: Scene,
    mode: str = "shaded",
    size: tuple[int, int] | None = None,
    nudge: float = 0.0,
) -> Translation:
    """POV-Ray SDL for ``scene``.

    Parameters
    ----------
    mode : {"shaded", "id"}
    size : (width, height), optional
        Only for the header's render command; the camera is resolution-independent.
    nudge : float
        Grow every subtracted or intersected operand by this fraction of the scene size
        (the documented remedy for coincident faces), to test whether a disagreement is
        a coincident-face ambiguity.
    """
    if mode not in MODES:
        raise ValueError(f"mode '{mode}', expected one of {', '.join(MODES)}")
    from csgcheck.scenes.geometry import scene_extent

    if nudge:
        scene = transform.nudge(scene, nudge, scene_extent(scene)[0])
    xres, yres = size or (scene.resolution.xres, scene.resolution.yres)
    deviations = _deviations(scene, mode)
    notes = _notes(scene, yres)
    lines = [
        f"// csgcheck: {comment_text(scene.name)} as POV-Ray 3.7 SDL, mode {mode}"
        + (f", nudge {number(nudge)}" if nudge else ""),
        f"// render: povray -D +W{xres} +H{yres} -A +FN16 File_Gamma=1.0 +Oout.png this.pov",
    ]
    lines += [f"// deviation: {comment_text_line(d)}" for d in deviations]
    lines += [f"// note: {comment_text_line(n)}" for n in notes]
    env_depth = effective_depth(scene)
    amb = scene.ambient.intens if mode == "shaded" else (0.0, 0.0, 0.0)
    lines += [
        "#version 3.7;",
        "global_settings {",
        "  assumed_gamma 1.0",
        "  adc_bailout 0",
        f"  max_trace_level {env_depth if mode == 'shaded' else 1}",
        f"  ambient_light rgb {vector(amb)}",
        "}",
        "background { rgb 0 }",
        "#default { texture { pigment { rgb 0 } finish { ambient 0 diffuse 0 } } }",
        _camera(scene),
    ]
    lines += _lights(scene, mode)
    union = "merge" if eye_inside(scene) else "union"
    trees = csg.forest(scene)
    bounds = cell_bounds(scene, trees)
    for tree in trees:
        lines.append(_object(scene, tree, mode, union, bounds))
    return Translation("\n".join(lines) + "\n", mode, deviations, notes)


def comment_text_line(text: str) -> str:
    """Free text for a comment line (:func:`csgcheck.translators.escape.comment_text`: as
    written, line breaks and other controls escaped)."""
    return comment_text(text)


def _lights(scene: Scene, mode: str) -> list[str]:
    out = []
    lw = scene.environment.loclwgt
    for k, lp in enumerate(scene.lamps):
        if mode == "shaded":
            glow = _mul(lw, lp.intens)
            out.append(
                f"light_source {{ {vector(lp.loc)} color rgb {vector(lp.intens)}\n"
                f"  looks_like {{ sphere {{ <0, 0, 0>, {number(lp.radius)} no_shadow "
                "texture { pigment { rgb 1 } "
                f"finish {{ ambient 0 diffuse 0 emission {vector(glow)} }} }} }} }}\n}}"
            )
        else:
            out.append(f"sphere {{ {vector(lp.loc)}, {number(lp.radius)} no_shadow\n{id_texture(LAMP_ID - k)}\n}}")
    return out


#: A cell's bounding box is its vertices' box grown by this share of its size and of its reach
#: from the origin, on every side: POV-Ray keeps its bounding boxes in float (``BBoxScalar``,
#: source/core/bounding/boundingbox.h), 6e-8 of a coordinate, and a box that rounding shrinks
#: inside the cell would drop its edge pixels.
BOUND_MARGIN = 1e-5


def cell_bounds(scene: Scene, trees=None) -> dict[int, tuple[tuple[float, ...], tuple[float, ...]]]:
    """Per convex cell (``id`` of the root of a bounded intersection of PLANEs,
    ``translators.polyhedra.find``) that is not subtracted, the box of its vertices, for its
    ``bounded_by``.

    Why: POV-Ray gives a plane an infinite bounding box ("it's always infinite",
    source/core/shape/plane.cpp ``Plane::Compute_BBox``) and an intersection the intersection of
    its children's (source/core/shape/csg.cpp ``CSG::Compute_BBox``): an intersection of planes
    stays unbounded, and every ray, shadow feelers too, meets every plane of every cell. With a
    ``bounded_by`` box the cell's bounding box is that box, and a ray that misses it skips the
    cell (``Ray_In_Bound`` before ``All_Intersections``, csg.cpp; POV-Ray 3.7 reference,
    "Bounded_By"). The box holds the whole cell (it is convex: its vertices' box), so the inside
    tests that use the bounding box are exact too, and ``bounded_by`` does not clip: the picture
    is the same (tests/test_import_polyhedra.py). Measured and not done: a box per plane (its
    face's) costs more than it saves, the ray's box test dearer than the plane's own (Basics/logo
    meshed, 80x60, one thread: 12.9 s of CPU against 8.6 s); a box per ``*`` node of a cell's
    tree (its faces' box) loses pixels, since that box does not hold the node's half-spaces and
    POV-Ray rejects inside tests by it (604 of 4720 pixels of a star prism). A subtracted cell
    (inverted by ``difference``) is left as it is. ``trees``: the forest whose nodes the ids are
    of (``csg.forest(scene)``, built anew when not given)."""
    from csgcheck.translators import polyhedra

    out: dict[int, tuple[tuple[float, ...], tuple[float, ...]]] = {}
    for root, poly in polyhedra.find(scene, trees).items():
        if poly.empty or poly.subtracted:
            continue
        v = poly.vertices
        pad = BOUND_MARGIN * (float(np.ptp(v, axis=0).max()) + float(np.abs(v).max()))
        out[id(root)] = (tuple(float(x) for x in v.min(axis=0) - pad), tuple(float(x) for x in v.max(axis=0) + pad))
    return out


def _bound_text(box) -> str:
    lo, hi = box
    return f"bounded_by {{ box {{ {vector(lo)}, {vector(hi)} }} }}"


def _object(scene: Scene, tree: csg.Tree, mode: str, union: str = "union", bounds=None) -> str:
    """A top-level solid as nested SDL (iteratively built, any depth); ``union`` is the
    word for ``+`` (``merge`` where the eye lies inside a solid: :func:`eye_inside`);
    ``bounds`` (:func:`cell_bounds`): a ``bounded_by`` box per convex cell of PLANEs."""
    bounds = bounds or {}
    words = {"+": union, "*": "intersection", "-": "difference"}
    text: dict[int, str] = {}
    for node in csg.postorder(tree):
        if isinstance(node, csg.Leaf):
            p = scene.primitives[node.index]
            tex = shaded_texture(scene, scene.material(p.matl)) if mode == "shaded" else id_texture(node.index + 1)
            text[id(node)] = f"{_shape(p)} // {comment_text(p.name)}\n{tex}\n}}"
        else:
            body = text.pop(id(node.left)) + "\n" + text.pop(id(node.right))
            if id(node) in bounds:
                body += "\n" + _bound_text(bounds[id(node)])
            text[id(node)] = f"{words[node.op]} {{ // {comment_text(node.name)}\n{body}\n}}"
    return text[id(tree)]
