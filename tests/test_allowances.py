"""Every allowance checked against what the renderer did not produce (issue 39, 1): a
tessellated renderer's allowance is what the scene asks at the requested tolerance, and its
meshes are measured against the scene's true surface (csgcheck/harness/judge/allowance.py).
Before, the allowance was the mesh's own measured deviation: a mesh builder drawing every
sphere 3 % or 10 % too large, or with fewer segments than asked, widened its own band and
passed, exit 0, on goruntu2 and a tangent-spheres scene. The faulty builders here are the
real mesh caster given another scene or another tolerance than the comparison's, on the
bundled scenes and on scenes of this file's own (tilted cones and cylinders, a small
sphere far off, another scale)."""

from __future__ import annotations

import dataclasses

import pytest

from csgcheck import scenes
from csgcheck.harness.judge.compare import compare
from csgcheck.harness.judge.flags import Kind, Verdict
from csgcheck.harness.renderers.mesh import MeshCaster
from csgcheck.scenes import transform
from csgcheck.scenes.model import Cone, CsgLine, Cylinder, Ground, Sphere
from csgcheck.scenes.request import RenderRequest
from tests.conftest import ROOT
from tests.test_tangent_surfaces import _scene


class LargerCurved(MeshCaster):
    """The mesh caster given the scene with every curved primitive ``factor`` times wider
    (spheres' radii; cones' and cylinders' too where ``all_curved``)."""

    def __init__(self, factor: float, all_curved: bool = False):
        self.factor, self.all_curved = factor, all_curved
        self.name = f"mesh-wider-{factor}"  # its own renders in a shared cache
        self.label = f"mesh, curved x{factor}"

    def render(self, scene, request):
        kinds = (Sphere, Cone, Cylinder) if self.all_curved else (Sphere,)
        prims = tuple(
            dataclasses.replace(p, radius=p.radius * self.factor) if isinstance(p, kinds) else p
            for p in scene.primitives
        )
        return super().render(dataclasses.replace(scene, primitives=prims), request)


class FewerSegments(MeshCaster):
    """The mesh caster building its meshes for ``factor`` times the tolerance it was asked
    for (about ``factor ** -0.5`` times the segments) while it says it was asked for the
    comparison's."""

    def __init__(self, factor: float):
        self.factor = factor
        self.name = f"mesh-tolerance-{factor}"
        self.label = f"mesh, tolerance x{factor}"

    def render(self, scene, request):
        asked = request.resolved(scene).tessellation_px
        out = super().render(scene, request.replace(tessellation_px=asked * self.factor))
        out.tolerance_px = asked
        return out


def _tessellation_flags(cmp):
    return [f for f in cmp.flags if f.kind is Kind.TESSELLATION]


def tilted() -> scenes.Scene:
    """A cone and a cylinder on slanted axes, minus a sphere, and a small sphere far off."""
    prims = [
        Ground("M", "G"),
        Cylinder((-120.0, 40.0, 60.0), (0.3, 0.5, 0.81), 45.0, 160.0, "T", "Y"),
        Cone((140.0, -20.0, 220.0), (-0.2, 0.1, -0.97), 70.0, 180.0, "R", "K"),
        Sphere((-80.0, 80.0, 170.0), 50.0, "R", "S"),
        Sphere((-420.0, 1400.0, 30.0), 14.0, "M", "F"),
    ]
    lines = [CsgLine("Y", "P", "S", "P", "-", "D"), CsgLine("D", "C", "K", "P", "+", "U")]
    return _scene(prims, lines, eye=(380.0, -900.0, 420.0), tilt=14.0)


SCENES = {
    "goruntu2": lambda: scenes.load("goruntu2"),
    "tangent_spheres": lambda: scenes.read(ROOT / "csgcheck" / "scenes" / "extreme" / "tangent_spheres.rt"),
    "tilted x0.01": lambda: transform.similarity(tilted(), 0.01, (3.0, -7.0, 0.0)),
}


@pytest.mark.parametrize("name", SCENES)
def test_faulty_mesh_builders_are_flagged_naming_the_primitive(name):
    """Clean, no tessellation flag; spheres 3 % and 10 % larger, or built for 2.04 times the
    tolerance (0.7 times the segments), are unexplained tessellation flags, one per faulty
    primitive, each naming it and what was measured."""
    s = SCENES[name]()
    clean = compare(s, RenderRequest(), ["ref", "mesh"])
    assert not _tessellation_flags(clean) and not clean.unexplained, [f.detail for f in clean.unexplained]
    curved = {i for i, p in enumerate(s.primitives) if isinstance(p, (Sphere, Cone, Cylinder))}
    spheres = {i for i in curved if isinstance(s.primitives[i], Sphere)}
    for renderer, faulty, words in (
        (LargerCurved(1.03), spheres, "off its true surface"),
        (LargerCurved(1.10), spheres, "off its true surface"),
        (FewerSegments(2.04), curved, "coarser than asked"),
    ):
        cmp = compare(s, RenderRequest(), ["ref", renderer], cache=clean.cache)
        flags = _tessellation_flags(cmp)
        named = {
            next(i for i, p in enumerate(s.primitives) if f.detail.split(": ", 1)[1].startswith(p.name + "'s"))
            for f in flags
        }
        assert cmp.status == "unexplained" and all(f.verdict is Verdict.UNEXPLAINED for f in flags), renderer.label
        # every faulty primitive the asked tessellation leaves deviating (a MIN_SEGMENTS one may not be)
        assert named <= faulty and len(named) >= max(1, len(faulty) - 1), (renderer.label, named, faulty)
        assert all(words in f.detail for f in flags), renderer.label


def test_a_cone_and_a_cylinder_drawn_wider_are_flagged():
    """Not only spheres: cones and cylinders 3 % wider have their rims' vertices off the
    true surface."""
    s = tilted()
    cmp = compare(s, RenderRequest(), ["ref", LargerCurved(1.03, all_curved=True)])
    names = {f.detail.split(": ", 1)[1].split("'s", 1)[0] for f in _tessellation_flags(cmp)}
    assert {"Y", "K", "S"} <= names, names
