"""Issue 26, part 5: every bundled ``.RT`` scene, written in OpenSCAD's own primitives
(``csgcheck.translators.scad_native``), exported by the real OpenSCAD 2021.01 (``openscad -o
model.csg``) and imported (``csgcheck.scenes.openscad_csg``), gives back the same solids within the
rounding of OpenSCAD's export (6 significant digits): each primitive's kind and parameters,
and the CSG tree's operators and shape, matched leaf by leaf.

What cannot come back, by design (the emitter's docstring): the camera and the lamps, the
POLYGON surfaces, a half-space's infinity (it is a slab over the solids' bounds, which comes
back as a BOX: checked as one), and of a material all but its diffuse colour up to 0.7.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from csgcheck import scenes
from csgcheck.harness.renderers import openscad
from csgcheck.scenes import csg, openscad_csg
from csgcheck.scenes.geometry import primitive_bounds, scene_extent
from csgcheck.scenes.inside import inside_primitive
from csgcheck.scenes.model import Box, Cone, Cylinder, Ground, Plane, Polygon, Scene, Sphere
from csgcheck.translators import scad_native

#: "Float rounding": OpenSCAD writes 6 significant digits (each number within 5e-6 of
#: itself), of numbers no larger than the scene (the emitter writes each primitive about the
#: scene's centre): 1e-5 of the scene's size (of a slab's own size for a half-space's slab).
#: Measured: at most 1.0e-6 of the size for the bundled scenes' primitives, 3.4e-6 of their
#: own for the slabs, 1.0e-6 for the turned and shifted scene below.
REL = 1e-5
#: The import's diffuse colour of a material (csgcheck.scenes.openscad_csg: DIFRFL = 0.7 colour, the
#: colour at most 1): what comes back of DIFRFL.
DIFFUSE_CAP = 0.7
SCENES = scenes.report_scenes()


def round_trip(scene: Scene, folder: Path) -> tuple[scad_native.NativeProgram, str, Scene]:
    """The program, OpenSCAD's CSG export of it, and the import of that."""
    program = scad_native.translate(scene)
    model = folder / f"{scene.name}.scad"
    model.write_text(program.text)
    text = openscad.export_csg(model)
    return program, text, openscad_csg.read_text(text, str(model), name=scene.name)


def solid_bounds(scene: Scene) -> np.ndarray:
    """The bounds of the scene's bounded solids (not its polygons): what a slab must cover."""
    boxes = [primitive_bounds(p) for p in scene.primitives if not isinstance(p, Polygon)]
    b = np.array([x for x in boxes if np.all(np.isfinite(x))])
    return np.concatenate([b[:, :3].min(0), b[:, 3:].max(0)])


def _corners(lo, hi) -> np.ndarray:
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


def _box_coords(q: Box, pts: np.ndarray) -> np.ndarray:
    """Points in the BOX's own coordinates (inside: every one in [0, 1])."""
    return np.linalg.solve(np.array([q.v1, q.v2, q.v3]).T, (pts - np.array(q.loc)).T).T


def _half_space(p) -> tuple[np.ndarray, float]:
    return (np.array([0.0, 0.0, 1.0]), 0.0) if isinstance(p, Ground) else (np.array(p.normal), p.offset)


def slab_faults(p, q, region: np.ndarray, tol: float) -> list[str]:
    """How BOX ``q`` fails to stand for half-space ``p`` over ``region`` (min xyz, max xyz):
    it must lie in the half-space with one face (4 corners) on its plane, hold every vertex
    of the region's part in the half-space, and its face reach under the region's corners."""
    n, d = _half_space(p)
    faults = []
    corners = np.array(q.loc) + _corners((0, 0, 0), (1, 1, 1)) @ np.array([q.v1, q.v2, q.v3])
    c = corners @ n + d
    on = np.flatnonzero(np.abs(c) <= tol)
    bits = _corners((0, 0, 0), (1, 1, 1)).astype(int)[on]
    if c.max() > tol:
        faults.append(f"a corner {c.max():.3g} outside the half-space")
    if len(on) != 4 or not any(len(set(bits[:, k])) == 1 for k in range(3)):
        faults.append(f"no face on the plane ({len(on)} corner(s) on it)")
    box = _corners(region[:3], region[3:])
    depth = box @ n + d
    vertices = [box[depth <= 0]]  # the region's part in the half-space: its corners there ...
    for i in range(8):  # ... and where its edges cross the plane
        for j in range(i + 1, 8):
            if np.count_nonzero(box[i] != box[j]) == 1 and depth[i] * depth[j] < 0:
                vertices.append([box[i] + (box[j] - box[i]) * depth[i] / (depth[i] - depth[j])])
    feet = box - np.outer(depth, n)  # the region's corners dropped onto the plane
    pts = np.concatenate([*vertices, feet])
    abc = _box_coords(q, pts)
    slack = tol / min(np.linalg.norm(v) for v in (q.v1, q.v2, q.v3))
    if not np.all((abc >= -slack) & (abc <= 1 + slack)):
        faults.append(f"{int(np.sum(~np.all((abc >= -slack) & (abc <= 1 + slack), axis=1)))} point(s) not covered")
    return faults


def _points(p) -> dict[str, np.ndarray]:
    """The points that fix a primitive, by name."""
    if isinstance(p, Sphere):
        return {"centre": np.array(p.loc)}
    if isinstance(p, (Box, scad_native.Slab)):
        loc = np.array(p.loc)
        return {"LOC": loc, "LOC+V1": loc + p.v1, "LOC+V2": loc + p.v2, "LOC+V3": loc + p.v3}
    if isinstance(p, Cylinder):
        return {"base": np.array(p.loc), "top": np.array(p.loc) + p.height * np.array(p.axis)}
    assert isinstance(p, Cone)
    return {"apex": np.array(p.loc), "base": np.array(p.base_centre)}


def primitive_faults(p, q, tol: float) -> list[str]:
    """How imported ``q`` differs from original ``p`` (both bounded, of one kind) by more than ``tol``."""
    faults = []
    want, got = _points(p), _points(q)
    for key in want:
        err = float(np.linalg.norm(want[key] - got[key]))
        if err > tol:
            faults.append(f"{key} off by {err:.3g}")
    if isinstance(p, (Sphere, Cylinder, Cone)) and abs(p.radius - q.radius) > tol:
        faults.append(f"radius {q.radius!r}, expected {p.radius!r}")
    return faults


def differences(original: Scene, program: scad_native.NativeProgram, imported: Scene) -> list[str]:
    """Every way ``imported`` is not ``original``'s solids: the expected tree (the original's
    solids but its polygons, folded left by ``+`` as the import folds the program's top level)
    walked beside the imported one; each leaf's kind and points within REL of the scene's size,
    a half-space's BOX checked as its slab, the materials' diffuse colours and partition."""
    size = scene_extent(original)[0]
    tol = REL * size
    region = solid_bounds(original)
    roots = [t for t in csg.forest(original) if not _is_polygon(original, t)]
    expected = roots[0]
    for r in roots[1:]:
        expected = csg.Node("+", expected, r, "top")
    got_roots = csg.forest(imported)
    out = []
    if len(got_roots) != 1:
        out.append(f"{len(got_roots)} solids at the top, expected their union")
    names: dict[str, str] = {}  # original material -> imported material
    colours: dict[str, tuple] = {}  # imported material -> the diffuse colour expected of it
    todo = [(expected, got_roots[0], "top")]
    while todo:
        e, g, path = todo.pop()
        if isinstance(e, csg.Node):
            if not isinstance(g, csg.Node) or g.op != e.op:
                out.append(f"{path}: {e.op} ({e.name}), found {g.op if isinstance(g, csg.Node) else 'a primitive'}")
                continue
            todo += [(e.left, g.left, f"{path}.{e.name}/left"), (e.right, g.right, f"{path}.{e.name}/right")]
            continue
        p = original.primitives[e.index]
        if not isinstance(g, csg.Leaf):
            out.append(f"{path}: {p.kind} {p.name}, found an operator {g.op}")
            continue
        q = imported.primitives[g.index]
        half = isinstance(p, (Ground, Plane))
        kind = "BOX" if half else p.kind
        if q.kind != kind:
            out.append(f"{path}: {p.kind} {p.name} came back as a {q.kind}, expected a {kind}")
            continue
        if half:  # a slab's numbers reach twice the scene's size: rounded to its own
            slab = program.slabs[e.index]
            own = REL * max(size, float(np.linalg.norm(np.add(np.add(slab.v1, slab.v2), slab.v3))))
            faults = slab_faults(p, q, region, own) + primitive_faults(slab, q, own)
        else:
            faults = primitive_faults(p, q, tol)
        out += [f"{path}: {p.kind} {p.name}: {f}" for f in faults]
        diffuse = tuple(min(x, DIFFUSE_CAP) for x in original.material(p.matl).difrfl)
        have = imported.material(q.matl).difrfl
        if max(abs(a - b) for a, b in zip(have, diffuse, strict=True)) > 1e-5:
            out.append(f"{path}: {p.kind} {p.name}: DIFRFL {have}, expected {diffuse}")
        if names.setdefault(p.matl, q.matl) != q.matl:
            out.append(f"{path}: material {p.matl} split into {names[p.matl]} and {q.matl}")
        if colours.setdefault(q.matl, diffuse) != diffuse:
            out.append(f"{path}: materials of colours {colours[q.matl]} and {diffuse} merged into {q.matl}")
    return out


def _is_polygon(scene: Scene, tree: csg.Tree) -> bool:
    return isinstance(tree, csg.Leaf) and isinstance(scene.primitives[tree.index], Polygon)


@pytest.mark.parametrize("spec", SCENES, ids=lambda s: Path(s).stem)
def test_every_bundled_scene_round_trips_through_openscad(tmp_path, spec):
    scene = scenes.resolve(spec)
    program, text, imported = round_trip(scene, tmp_path)
    assert differences(scene, program, imported) == []
    # each solid was a native OpenSCAD node of its kind, nothing a mesh
    kinds = [p.kind for p in scene.primitives]
    assert text.count("sphere(") == kinds.count("SPHERE")
    assert text.count("cylinder(") == kinds.count("CYLINDER") + kinds.count("CONE")
    assert text.count("cube(") == kinds.count("BOX") + kinds.count("GROUND") + kinds.count("PLANE")
    assert "polyhedron(" not in text and "PLANE" not in {p.kind for p in imported.primitives}
    polygons = [p.name for p in scene.primitives if p.kind == "POLYGON"]
    assert sorted(n.split()[1].rstrip(":") for n in program.notes if n.startswith("POLYGON")) == sorted(polygons)


@pytest.fixture(scope="module")
def features(tmp_path_factory):
    """``features`` (every kind: a GROUND, a PLANE, a POLYGON, tilted cylinders and a cone, a
    sheared box) round-tripped once."""
    scene = scenes.load("features")
    return (scene, *round_trip(scene, tmp_path_factory.mktemp("features")))


def _replace(scene: Scene, name: str, **changes) -> Scene:
    prims = tuple(dataclasses.replace(p, **changes) if p.name == name else p for p in scene.primitives)
    return dataclasses.replace(scene, primitives=prims)


def _first(scene: Scene, kind: str):
    return next(p for p in scene.primitives if p.kind == kind)


def _perturbed(imported: Scene, what: str, tol: float, original: Scene, program) -> tuple[Scene, str]:
    """``imported`` changed in one way by a few tolerances; and the words its difference names."""
    step = 3 * tol
    if what == "sphere radius":
        s = _first(imported, "SPHERE")
        return _replace(imported, s.name, radius=s.radius + step), "radius"
    if what == "box edge":
        b = _first(imported, "BOX")
        return _replace(imported, b.name, v1=(b.v1[0] + step, *b.v1[1:])), "LOC+V1 off"
    if what == "cylinder tilt":
        y = _first(imported, "CYLINDER")
        turned = np.array(y.axis) + np.array([0.0, 0.0, step / y.height])
        return _replace(imported, y.name, direct=tuple(turned / np.linalg.norm(turned))), "top off"
    if what == "cone apex":
        k = _first(imported, "CONE")
        return _replace(imported, k.name, loc=(k.loc[0] + step, *k.loc[1:])), "apex off"
    if what == "operator":
        lines = list(imported.csg)
        lines[0] = dataclasses.replace(lines[0], op="*" if lines[0].op == "-" else "-")
        return dataclasses.replace(imported, csg=tuple(lines)), "found"
    if what == "operands swapped":
        lines = list(imported.csg)
        a = lines[0]
        lines[0] = dataclasses.replace(
            a, left=a.right, left_class=a.right_class, right=a.left, right_class=a.left_class
        )
        return dataclasses.replace(imported, csg=tuple(lines)), "came back as"
    ground = original.primitives.index(_first(original, "GROUND"))
    slab_name = imported.primitives[program.order.index(ground)].name
    slab = next(p for p in imported.primitives if p.name == slab_name)
    if what == "slab off its plane":
        return _replace(imported, slab_name, loc=(*slab.loc[:2], slab.loc[2] + step)), "outside the half-space"
    if what == "slab too small":
        return _replace(imported, slab_name, v1=tuple(0.3 * x for x in slab.v1)), "not covered"
    if what == "colour":
        s = _first(imported, "SPHERE")
        m = dataclasses.replace(imported.material(s.matl), type="X", difrfl=(0.1, 0.1, 0.1))
        return _replace(dataclasses.replace(imported, materials=(*imported.materials, m)), s.name, matl="X"), "DIFRFL"
    if what == "material split":
        s = _first(imported, "SPHERE")
        m = dataclasses.replace(imported.material(s.matl), type="X")
        return _replace(dataclasses.replace(imported, materials=(*imported.materials, m)), s.name, matl="X"), "split"
    assert what == "extra solid"
    extra = dataclasses.replace(_first(imported, "SPHERE"), name="EXTRA")
    return dataclasses.replace(imported, primitives=(*imported.primitives, extra)), "solids at the top"


PERTURBATIONS = (
    "sphere radius",
    "box edge",
    "cylinder tilt",
    "cone apex",
    "operator",
    "operands swapped",
    "slab off its plane",
    "slab too small",
    "colour",
    "material split",
    "extra solid",
)


@pytest.mark.parametrize("what", PERTURBATIONS)
def test_the_comparison_finds_each_difference_of_a_few_tolerances(features, what):
    """The comparison is not blind: the imported ``features`` changed in one way by three
    tolerances (or one operator, one material) no longer matches, and says how."""
    original, program, _, imported = features
    assert differences(original, program, imported) == []
    tol = REL * scene_extent(original)[0]
    changed, words = _perturbed(imported, what, tol, original, program)
    found = differences(original, program, changed)
    assert found and any(words in f for f in found), found


def test_a_scene_changed_before_the_round_trip_does_not_match_the_original(tmp_path):
    """Through OpenSCAD: goruntu1 with one sphere 10 tolerances larger comes back as itself,
    not as goruntu1."""
    scene = scenes.load("goruntu1")
    tol = REL * scene_extent(scene)[0]
    sphere = _first(scene, "SPHERE")
    grown = _replace(scene, sphere.name, radius=sphere.radius + 10 * tol)
    program, _, imported = round_trip(grown, tmp_path)
    assert differences(grown, program, imported) == []
    found = differences(scene, program, imported)
    assert len(found) == 1 and f"SPHERE {sphere.name}: radius" in found[0], found


def test_the_slab_holds_the_half_spaces_points_within_the_bounds(features):
    """The slab standing in for each half-space holds, among points spread over the solids'
    bounds grown by a quarter of their diagonal on every side (the solids stand on the
    ground: their bounds hold none of it), exactly the points of the half-space (but those
    within rounding of its plane)."""
    original, program, _, imported = features
    region = solid_bounds(original)
    grow = 0.25 * np.linalg.norm(region[3:] - region[:3])
    pts = np.random.default_rng(26).uniform(region[:3] - grow, region[3:] + grow, (20000, 3))
    tol = REL * scene_extent(original)[0]
    for i, p in enumerate(original.primitives):
        if isinstance(p, (Ground, Plane)):
            q = imported.primitives[program.order.index(i)]
            n, d = _half_space(p)
            clear = np.abs(pts @ n + d) > tol
            want, got = inside_primitive(p, pts), inside_primitive(q, pts)
            assert want[clear].sum() > 1000 and (~want[clear]).sum() > 1000
            assert np.array_equal(want[clear], got[clear])


def _turned(scene: Scene, rot: np.ndarray, scale: float, shift) -> Scene:
    """``scene`` turned by ``rot``, scaled and shifted: numbers of every digit, far from the
    origin (the GROUND becomes the PLANE it is turned into; the camera is left alone)."""
    shift = np.asarray(shift, float)

    def point(v) -> tuple[float, float, float]:
        return tuple(float(x) for x in scale * (rot @ np.asarray(v, float)) + shift)  # type: ignore[return-value]

    def vector(v) -> tuple[float, float, float]:
        return tuple(float(x) for x in scale * (rot @ np.asarray(v, float)))  # type: ignore[return-value]

    out = []
    for p in scene.primitives:
        if isinstance(p, Sphere):
            out.append(dataclasses.replace(p, loc=point(p.loc), radius=scale * p.radius))
        elif isinstance(p, Box):
            out.append(dataclasses.replace(p, loc=point(p.loc), v1=vector(p.v1), v2=vector(p.v2), v3=vector(p.v3)))
        elif isinstance(p, (Cone, Cylinder)):
            out.append(
                dataclasses.replace(
                    p, loc=point(p.loc), direct=vector(p.direct), radius=scale * p.radius, height=scale * p.height
                )
            )
        elif isinstance(p, (Ground, Plane)):
            n, d = _half_space(p)
            m = rot @ n  # n . x + d <= 0 turned: m . y + (scale d - m . shift) <= 0
            coef = (*(float(x) for x in m), float(scale * d - m @ shift))
            out.append(Plane(coef, p.matl, p.name))  # type: ignore[arg-type]
        else:
            out.append(dataclasses.replace(p, vertices=tuple(point(v) for v in p.vertices)))
    return dataclasses.replace(scene, primitives=tuple(out))


def test_a_turned_scaled_scene_far_from_the_origin_round_trips(tmp_path):
    """``operators`` (every kind under every operator) turned by a seeded rotation, scaled by
    0.37 and moved 4e6 away: every number of the program has all its digits, and the
    coordinates are 6 digits of rounding larger than the scene would bear."""
    q, r = np.linalg.qr(np.random.default_rng(26).normal(size=(3, 3)))
    rot = q * np.sign(np.diag(r))
    rot *= np.linalg.det(rot)  # a proper rotation (det +1)
    scene = _turned(scenes.read(scenes.OWN / "operators.rt"), rot, 0.37, (3.7e6, -1.2e6, 5.3e5))
    assert any(p.kind == "PLANE" for p in scene.primitives)
    program, _, imported = round_trip(scene, tmp_path)
    assert differences(scene, program, imported) == []


def test_six_digits_of_the_coordinates_themselves_would_not_round_trip(tmp_path):
    """Why the emitter writes about an origin: the far ``g1_shifted_1e7`` round-trips, but
    its imported primitives moved to their coordinates' own 6 significant digits (what the
    export does to numbers written where they are) no longer match."""
    scene = scenes.read(scenes.OWN / "g1_shifted_1e7.rt")
    program, _, imported = round_trip(scene, tmp_path)
    assert differences(scene, program, imported) == []
    six = tuple(dataclasses.replace(p, loc=tuple(scad_native.rounded(x) for x in p.loc)) for p in imported.primitives)
    found = differences(scene, program, dataclasses.replace(imported, primitives=six))
    assert len(found) >= 5 and all("off by" in f for f in found), found
