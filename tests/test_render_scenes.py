"""The reference renderer on the bundled scenes: precision agreement, finiteness, the
scene-specialised program, its cache, and the render command."""

from __future__ import annotations

import numpy as np
import pytest

from csgcheck import scenes
from csgcheck.harness.cli import main
from csgcheck.harness.judge.regions import edge_band
from csgcheck.reference_renderer import build, program, raycast, render
from csgcheck.scenes import images
from csgcheck.scenes.model import Lamp, Resolution, Sphere
from csgcheck.scenes.request import RenderRequest

from .strategies import simple_scene

SIZE = (640, 400)


@pytest.fixture(scope="module")
def renders():
    out = {}
    for name in scenes.bundled():
        s = scenes.load(name)
        out[name] = {p: render(s, RenderRequest(size=SIZE, precision=p)) for p in ("fp32", "fp64")}
    return out


@pytest.mark.parametrize("name", scenes.bundled())
def test_fp32_and_fp64_id_maps_agree_off_the_edge_band(renders, name):
    r32, r64 = renders[name]["fp32"], renders[name]["fp64"]
    differ = r32.ids != r64.ids
    assert not np.any(differ & ~edge_band(r64.ids)), "fp32/fp64 IDs differ away from an edge"
    assert differ.sum() <= 1e-3 * differ.size  # measured: 0 to 3 pixels of 256000
    colour = np.abs(r32.colour - r64.colour).max(axis=2) > 2 / 255
    assert colour.sum() <= 1e-3 * colour.size  # measured: 13-14 pixels (far checker edges)


@pytest.mark.parametrize("name", scenes.bundled())
def test_no_nan_or_inf(renders, name):
    for r in renders[name].values():
        for arr in (r.colour, r.depth, r.normal):
            assert np.all(np.isfinite(arr))
        assert r.ids.min() >= -2 and r.ids.max() < len(scenes.load(name).primitives)


def test_scene1_shows_its_primitives(renders):
    s = scenes.load("goruntu1")
    seen = {s.primitives[i].name for i in np.unique(renders["goruntu1"]["fp64"].ids) if i >= 0}
    # P6 is only a cut (its surfaces appear flipped inside the gate); P7 hides under the lintel
    assert {"P10", "P1", "P3", "P4", "P9", "P5", "P8", "P6"} <= seen


def test_normals_face_the_eye(renders):
    for name in scenes.bundled():
        r = renders[name]["fp64"]
        cam = scenes.Camera.from_scene(scenes.load(name), SIZE)
        d = cam.ray_directions()
        hit = r.ids >= 0
        facing = np.sum(d * r.normal, axis=2)[hit]
        assert np.mean(facing < 0) > 0.999, name


def test_sphere_only_program_has_no_box_cone_or_reflection_code():
    scene = simple_scene([Sphere((0.0, 0.0, 0.0), 10.0, "M", "S")], lamps=[Lamp((0, -100, 100), 5, (1, 1, 1))])
    packed = program.pack(scene)
    src = raycast.kernel_source(packed)
    # no definition of another kind's intersection or of the reflection step is compiled
    for absent in (
        "int box_span(",
        "int cone_span(",
        "int cylinder_span(",
        "int halfspace_span(",
        "int reflect_step(",
    ):
        assert absent not in src, absent
    assert "int sphere_span(" in src
    for flag in ("HAS_BOX", "HAS_CONE", "HAS_CYLINDER", "HAS_HALFSPACE", "HAS_REFLECTION", "HAS_CHECKER"):
        assert flag not in packed.defines
    reflective = simple_scene([Sphere((0.0, 0.0, 0.0), 10.0, "M", "S")], rdepth=3)
    assert "int reflect_step(" in raycast.kernel_source(program.pack(reflective))


def test_scene1_program_has_its_kinds():
    packed = program.pack(scenes.load("goruntu1"))
    for flag in ("HAS_SPHERE", "HAS_BOX", "HAS_CONE", "HAS_HALFSPACE", "HAS_CHECKER", "HAS_SHADOWS"):
        assert flag in packed.defines
    assert "HAS_CYLINDER" not in packed.defines and "HAS_REFLECTION" not in packed.defines


def test_programs_are_cached_on_disk(tmp_path, monkeypatch):
    monkeypatch.setenv("CSGCHECK_CACHE", str(tmp_path))
    scene = simple_scene([Sphere((0.0, 0.0, 0.0), 10.0, "M", "S")], size=(16, 10))
    first = render(scene, RenderRequest(csg_tolerance=3e-7))  # a tolerance no other test uses: a new program
    kept = "*.built" if build.platform_caches_builds(build.get_device()) else "*.bin"  # a record on PoCL
    assert list(tmp_path.glob(kept))
    monkeypatch.setattr(build, "_programs", {})
    again = render(scene, RenderRequest(csg_tolerance=3e-7))
    assert again.cached
    assert np.array_equal(first.ids, again.ids)


def test_window_outside_xrange_yrange_is_black():
    s = scenes.load("goruntu2")
    s = type(s)(
        Resolution(320, 200, None, 1.0, 1.0, (0.25, 0.75), (0.5, 1.0)),
        *[getattr(s, f) for f in ("environment", "observer", "ambient", "materials", "lamps", "primitives", "csg")],
    )
    r = render(s)
    full = render(scenes.load("goruntu2"))
    assert np.all(r.colour[:100] == 0) and np.all(r.ids[:, :80] == -1) and np.all(r.ids[:, 240:] == -1)
    assert np.array_equal(r.colour[100:, 80:240], full.colour[100:, 80:240])


def test_samples_smooth_edges_but_keep_flat_areas():
    s = scenes.load("goruntu2")
    one, four = render(s, RenderRequest(size=(160, 100))), render(s, RenderRequest(size=(160, 100), samples=4))
    assert np.array_equal(one.ids, four.ids)  # AOVs from the pixel centre
    levels_one = len(np.unique(one.colour[..., 1]))
    levels_four = len(np.unique(four.colour[..., 1]))
    assert levels_four > levels_one
    assert np.mean(np.abs(one.colour - four.colour)) < 0.02


def test_render_command_writes_png_and_aov(tmp_path, capsys):
    out, aov = tmp_path / "g1.png", tmp_path / "g1.npz"
    assert main(["render", "goruntu1", "-o", str(out), "--size", "160x100", "--aov", str(aov)]) == 0
    img = images.read(out)
    assert img.shape == (100, 160, 3) and img.dtype == np.uint8 and img.max() > 100
    data = np.load(aov)
    assert data["prim"].shape == (100, 160) and data["normal"].shape == (100, 160, 3)
    assert set(np.unique(data["prim"])) >= {-1, 0}
    assert "Mpixel/s" in capsys.readouterr().out
    out16 = tmp_path / "g1_16.png"
    assert main(["render", str(scenes.LIBRARY / "goruntu1.rt"), "-o", str(out16), "--size", "160x100", "--16bit"]) == 0
    img16 = images.read(out16)
    assert img16.dtype == np.uint16
    assert np.max(np.abs(img16.astype(float) / 257 - img.astype(float))) <= 1.0


def test_render_command_errors_are_one_line(tmp_path, capsys):
    assert main(["render", "goruntu1", "--samples", "99", "-o", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "samples 99" in err
    assert not (tmp_path / "x.png").exists()
    assert main(["render", "goruntu1", "--size", "0x5"]) == 2
    assert main(["render", str(tmp_path / "missing.rt")]) == 2


def test_top_level_unions_are_split_into_bounded_solids():
    s = scenes.load("goruntu1")
    roots = program.split_top_unions(scenes.csg.forest(s))
    assert [t.name for t in roots] == ["C9", "P10", "P1", "P3", "P4", "P7"]
    packed = program.pack(s)
    # every BEGIN guard of C9's chain of differences shares P9's box: one guard, not three
    begins = [ins for ins in packed.program if ins[0] == program.OP_BEGIN and ins[3] == 0]
    assert len(begins) == 1


def test_bvh_and_interpreter_give_the_same_picture(monkeypatch):
    """The generated tracer with and without its BVH and the interpreted tracer (GENERIC_TRACE,
    used for large programs) draw the same picture of a flat union of 60 spheres."""
    import dataclasses

    base = scenes.load("goruntu2")
    prims = [Sphere((-200.0 + 40 * (i % 10), -100.0 + 40 * (i // 10), 40.0), 15.0, "A3", f"S{i}") for i in range(60)]
    s = dataclasses.replace(base, primitives=(base.primitives[0], *prims), csg=())
    monkeypatch.setattr(program, "GENERATED_MAX_INSTRUCTIONS", 10**6)
    with_bvh = render(s, RenderRequest(size=(160, 100), precision="fp64"))
    assert "trace_bvh_solid" in raycast.kernel_source(program.pack(s, RenderRequest(size=(160, 100), precision="fp64")))
    monkeypatch.setattr(program, "BVH_MIN_SOLIDS", 10**6)
    without = render(s, RenderRequest(size=(160, 100), precision="fp64"))
    assert "trace_bvh_solid" not in raycast.kernel_source(
        program.pack(s, RenderRequest(size=(160, 100), precision="fp64"))
    )
    monkeypatch.setattr(program, "BVH_MIN_SOLIDS", 8)
    monkeypatch.setattr(program, "GENERATED_MAX_INSTRUCTIONS", 0)
    interpreted = render(s, RenderRequest(size=(160, 100), precision="fp64"))
    assert "GENERIC_TRACE" in interpreted.defines
    for other in (without, interpreted):
        assert np.array_equal(with_bvh.ids, other.ids)
        assert np.allclose(with_bvh.colour, other.colour, atol=1e-6)
    assert len(np.unique(with_bvh.ids)) > 30


def test_the_generic_program_renders_what_the_specialised_one_does():
    """One generic program serves every scene (issue 12: a one-off scene's build takes ~100
    times its render); its pictures must be the specialised program's, bit for bit, and the
    same from run to run (a feature compiled in that the scene does not use must not read
    past its data: polygons counted from a dummy entry once made them vary)."""
    from csgcheck.harness.fuzz.generate import GeneratorOptions, generate

    cases = [scenes.load(n) for n in scenes.bundled()] + [generate(5, i, GeneratorOptions((48, 30))) for i in range(8)]
    for s in cases:
        request = RenderRequest(size=(48, 30))
        special = render(s, request, kind=raycast.Program.SPECIALISED)
        generic = [render(s, request, kind=raycast.Program.GENERIC) for _ in range(2)]
        assert generic[0].program is raycast.Program.GENERIC and "GENERIC_TRACE" in generic[0].defines
        for g in generic:
            assert np.array_equal(g.ids, special.ids), s.name
            assert np.array_equal(g.colour, special.colour), s.name
    auto = render(cases[-1], RenderRequest(size=(48, 30)), kind=raycast.Program.AUTO)
    assert auto.program is raycast.Program.SPECIALISED  # built just above: no reason to interpret it


def test_a_render_with_planted_faults_takes_the_generic_program(monkeypatch, tmp_path):
    """A self-test renders each scene once per fault: the reference's default renders a
    faulty request with AUTO (one generic build per fault, not one per scene and fault),
    with the picture the scene's own program makes under that fault; the clean request, or
    a program asked for by name, keeps its program."""
    from csgcheck.harness.renderers import Reference
    from csgcheck.reference_renderer import build

    monkeypatch.setenv("CSGCHECK_CACHE", str(tmp_path))  # AUTO takes a program built already:
    monkeypatch.setattr(build, "_programs", {})  # none on disk, none in this process (another test's)
    s = scenes.load("goruntu2")
    faulty = RenderRequest(size=(48, 30), faults={"no-shadows"})
    out = Reference().render(s, faulty)
    assert out.timings["program"] == "generic"
    assert Reference().render(s, RenderRequest(size=(48, 30))).timings["program"] == "specialised"
    own = Reference(program=raycast.Program.SPECIALISED).render(s, faulty)
    assert own.timings["program"] == "specialised"
    assert np.array_equal(out.ids, own.ids) and np.allclose(out.colour, own.colour, atol=1e-5)
    # the fault's one build serves a scene of another reflection depth (RDEPTH 2 against 1)
    deeper = scenes.load("features")
    assert deeper.environment.rdepth != s.environment.rdepth
    assert Reference().render(deeper, faulty).timings["cached"]
    # a scene fault changes the scene, not the kernel: the scene's own program
    assert (
        Reference().render(s, RenderRequest(size=(48, 30), faults={"sphere-larger"})).timings["program"]
        == "specialised"
    )
