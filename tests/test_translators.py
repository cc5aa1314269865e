"""The translators against the real POV-Ray, OpenSCAD, manifold3d and Embree: every scene
converts and renders, meshes are manifold with the right volume, the cameras agree to
half a pixel, and scenes without coincident faces agree with the reference renderer."""

from __future__ import annotations

import dataclasses
import json
import math
from io import BytesIO

import numpy as np
import pytest
from PIL import Image

from csgcheck import scenes
from csgcheck.harness.cli import main
from csgcheck.harness.renderers import mesh as meshcast
from csgcheck.harness.renderers import openscad, povray, process
from csgcheck.reference_renderer import program, render
from csgcheck.scenes import Camera, csg, images
from csgcheck.scenes.geometry import primitive_bounds
from csgcheck.scenes.inside import inside_tree
from csgcheck.scenes.model import Cone, Cylinder, Material, Sphere
from csgcheck.scenes.request import RenderRequest
from csgcheck.translators import mesh, palette, pov, scad

from .strategies import simple_scene

FORMATS = ("pov", "scad", "stl", "obj", "glb", "3mf")
NO_COINCIDENT_FACES = ("goruntu2", "features")
SIZE = (640, 400)


#: Share of pixels a converted scene's picture must show as the reference does: POV-Ray's
#: colour within 8/255 (the specular cut and coincident faces differ), the mesh's ID colours,
#: OpenSCAD's foreground (the tessellation differs at the edges).
AGREEMENT = 0.9


@pytest.mark.parametrize("name", scenes.bundled())
def test_every_scene_converts_to_every_format_and_renders(name, tmp_path, capsys):
    """Every format is written; each rendered one shows the scene as the reference does:
    POV-Ray's colours, OpenSCAD's and the mesh's primitives (their pictures are ID colours)."""
    s = scenes.load(name)
    ref = render(s, RenderRequest(size=(160, 100)))
    # POV-Ray's picture is shaded, the mesh's is ID colours, OpenSCAD's preview is lit by
    # OpenSCAD: its foreground is compared (csgcheck.translators.scad.BACKGROUND elsewhere)
    expected = {
        "pov": images.quantize(ref.colour).astype(int),
        "glb": images.quantize(palette.id_colours(ref.ids, len(s.primitives))).astype(int),
    }
    for fmt in FORMATS:
        out = tmp_path / f"{name}.{fmt}"
        args = ["convert", name, "--to", fmt, "-o", str(out), "--size", "160x100", "--json"]
        if fmt in ("pov", "scad", "glb"):
            args.append("--render")
        if fmt == "scad":  # the program the OpenSCAD renderer previews (native: test_convert_output.py)
            args += ["--scad-style", "preview"]
        assert main(args) == 0, fmt
        report = json.loads(capsys.readouterr().out)
        assert out.stat().st_size > 0 and report["format"] == fmt
        if "rendered" in report:
            img = np.asarray(Image.open(report["rendered"]).convert("RGB")).astype(int)
            assert img.shape == (100, 160, 3)
            if fmt == "scad":
                same = ((img != scad.BACKGROUND).any(axis=2) == (ref.ids != -1)).mean()
            else:
                same = (np.abs(img - expected[fmt]).max(axis=2) <= (8 if fmt == "pov" else 0)).mean()
            assert same >= AGREEMENT, (fmt, same)


@pytest.mark.parametrize("name", scenes.bundled())
def test_povray_renders_both_modes(name):
    s = scenes.load(name)
    for mode in pov.MODES:
        run = povray.run_povray(pov.translate(s, mode).text, (160, 100), name)
        assert run.image.dtype == np.uint16 and run.image.max() > 0
        assert run.trace_seconds is not None and run.wall_seconds > 0
    ids = pov.decode_ids((run.image >> 8).astype(np.uint8))
    assert set(np.unique(ids)) <= {-2, -1, *range(len(s.primitives))}
    # the ID pass shows the reference's primitives (coincident faces aside)
    assert (ids == render(s, RenderRequest(size=(160, 100))).ids).mean() >= AGREEMENT


@pytest.mark.parametrize("name", scenes.bundled())
def test_openscad_preview_and_stl_export(name, tmp_path):
    s = scenes.load(name)
    tr = scad.translate(s, tol_px=2.0, size=(160, 100))
    png, _, _ = openscad.run_openscad(tr.text, "out.png", name, ["--imgsize=160,100", *tr.camera_args])
    img = np.asarray(Image.open(BytesIO(png)).convert("RGB"))
    ids = scad.decode_preview(img, len(s.primitives))
    assert (ids >= 0).mean() > 0.3
    stl, _, _ = openscad.run_openscad(tr.text, "out.stl", name, timeout=240)
    assert stl.lstrip().startswith(b"solid") and stl.count(b"facet normal") > 100


def _surface_area(p) -> float:
    if isinstance(p, Sphere):
        return 4 * math.pi * p.radius**2
    if isinstance(p, Cylinder):
        return 2 * math.pi * p.radius * (p.height + p.radius)
    if isinstance(p, Cone):
        return math.pi * p.radius * (math.hypot(p.radius, p.height) + p.radius)
    return 0.0


@pytest.mark.parametrize("name", scenes.bundled())
def test_meshes_are_manifold_with_the_csg_volume(name):
    s = scenes.load(name)
    roots = [
        t
        for t in program.split_top_unions(csg.forest(s))
        if np.all(np.isfinite(_bounds(s, t))) and s.primitives[next(csg.leaves(t)).index].kind != "POLYGON"
    ]
    ms = mesh.build(s, trees=tuple(roots))
    rng = np.random.default_rng(3)
    for tree, solid in zip(roots, ms.solids, strict=True):
        assert solid.status().name == "NoError"
        tm = mesh.triangles(dataclasses.replace(ms, solids=[solid]))
        if tm.count == 0:
            continue
        import trimesh

        assert trimesh.Trimesh(tm.vertices, tm.triangles, process=False).is_watertight
        b = _bounds(s, tree)
        n = 400_000
        pts = b[:3] + rng.random((n, 3)) * (b[3:] - b[:3])
        frac = inside_tree(s, tree, pts).mean()
        box = float(np.prod(b[3:] - b[:3]))
        v_mc, sigma = frac * box, box * math.sqrt(frac * (1 - frac) / n)
        leaves = [leaf.index for leaf in csg.leaves(tree)]
        tess_bound = sum(
            _surface_area(s.primitives[i]) * ms.tessellation[i].deviation
            for i in leaves
            if ms.tessellation[i] is not None
        )
        assert abs(solid.volume() - v_mc) <= 4 * sigma + tess_bound, (tree.name, solid.volume(), v_mc)


def _bounds(s, tree) -> np.ndarray:
    from csgcheck.reference_renderer.program import _node_bounds_of

    return csg.fold(tree, lambda leaf: primitive_bounds(s.primitives[leaf.index]), _node_bounds_of)


def _centroid(mask: np.ndarray) -> tuple[float, float]:
    ys, xs = np.nonzero(mask)
    assert len(xs) > 10
    return float(xs.mean() + 0.5), float(ys.mean() + 0.5)


def test_small_sphere_centroid_within_half_a_pixel_everywhere():
    dot = Sphere((-60.0, 80.0, 130.0), 6.0, "M", "DOT")
    s = simple_scene(
        [dot],
        materials=[Material("M", "DUZ", (1.0, 1.0, 1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 1.0)],
        obspos=(450.0, -850.0, 300.0),
        rotate=-25.0,
        tilt=8.0,
        size=SIZE,
    )
    want = Camera.from_scene(s).project(dot.loc)[:2]
    ref = render(s, RenderRequest(precision="fp64")).ids == 0
    pov_ids = pov.decode_ids((povray.run_povray(pov.translate(s, "id").text, SIZE).image >> 8).astype(np.uint8))
    tr = scad.translate(s, size=SIZE)
    png, _, _ = openscad.run_openscad(tr.text, "out.png", "dot", [f"--imgsize={SIZE[0]},{SIZE[1]}", *tr.camera_args])
    scad_ids = scad.decode_preview(np.asarray(Image.open(BytesIO(png)).convert("RGB")), 1)
    cast = meshcast.cast(s, mesh.triangles(mesh.build(s, size=SIZE)), SIZE).ids
    for label, m in (
        ("reference", ref),
        ("povray", pov_ids == 0),
        ("openscad", scad_ids == 0),
        ("mesh", cast == 0),
    ):
        c = _centroid(m)
        assert math.dist(c, want) < 0.5, (label, c, want)


def _agreement(name: str) -> dict[str, float]:
    s = scenes.load(name)
    ref = render(s, RenderRequest(size=SIZE, precision="fp64", specular="blinn"))
    pov_id = pov.decode_ids((povray.run_povray(pov.translate(s, "id").text, SIZE, name).image >> 8).astype(np.uint8))
    shaded = povray.run_povray(pov.translate(s, "shaded").text, SIZE, name).image / 65535.0
    cast = meshcast.cast(s, mesh.triangles(mesh.build(s, size=SIZE)), SIZE).ids
    return {
        "pov_id": float((pov_id == ref.ids).mean()),
        "mesh_id": float((cast == ref.ids).mean()),
        "pov_shaded": float((np.abs(shaded - np.clip(ref.colour, 0, 1)).max(axis=2) <= 2 / 255).mean()),
    }


@pytest.mark.parametrize("name", NO_COINCIDENT_FACES)
def test_scenes_without_coincident_faces_agree_with_the_reference(name):
    for what, share in _agreement(name).items():
        assert share >= 0.999, (what, share)


def test_nudge_removes_scene1_coincident_face_disagreement():
    s = scenes.load("goruntu1")
    ref = render(s, RenderRequest(size=(320, 200), precision="fp64")).ids

    def pov_ids(nudge: float) -> np.ndarray:
        img = povray.run_povray(pov.translate(s, "id", nudge=nudge).text, (320, 200)).image
        return pov.decode_ids((img >> 8).astype(np.uint8))

    plain, nudged = (pov_ids(0.0) == ref).mean(), (pov_ids(1e-4) == ref).mean()
    assert plain < 0.99 and nudged > 0.999


def test_deviations_name_the_specular_cut(capsys, tmp_path):
    for name in ("goruntu1", "goruntu2", "goruntu3"):
        devs = pov.translate(scenes.load(name)).deviations
        assert [d.split(":")[0] for d in devs] == ["specular-cut"]
    assert pov.translate(scenes.load("goruntu1"), "id").deviations == []
    out = tmp_path / "g1.pov"
    assert main(["convert", "goruntu1", "--to", "pov", "--strict", "-o", str(out)]) == 2
    assert "specular-cut" in capsys.readouterr().err and not out.exists()
    text = pov.translate(scenes.load("goruntu1")).text
    assert "// deviation: specular-cut" in text


def test_names_cannot_inject_code(tmp_path):
    evil = 'P1 } sphere { <0,0,0>, 1000 } #declare X = 1; //\n} cube(1000); "'
    base = scenes.load("goruntu2")
    s = dataclasses.replace(
        base,
        name=evil,
        primitives=tuple(dataclasses.replace(p, name=evil + p.name) for p in base.primitives),
        csg=tuple(
            dataclasses.replace(
                ln,
                left=evil + ln.left if ln.left_class == "P" else ln.left,
                right=evil + ln.right if ln.right_class == "P" else ln.right,
            )
            for ln in base.csg
        ),
    )
    for text in (pov.translate(s).text, pov.translate(s, "id").text, scad.translate(s, tol_px=2).text):
        # the names are kept as written, inside line comments, their line break escaped
        for line in text.splitlines():
            for piece in ("sphere { <0,0,0>, 1000", "cube(1000)", '"'):
                assert piece not in line or line.index(piece) > line.index("//"), line
        assert "//\\n} cube(1000)" in text
    # the evil names change nothing in the pictures
    a = povray.run_povray(pov.translate(s, "id").text, (160, 100)).image
    b = povray.run_povray(pov.translate(base, "id").text, (160, 100)).image
    assert np.array_equal(a, b)


def test_missing_failing_hanging_and_blank_tools(tmp_path, monkeypatch):
    with monkeypatch.context() as m:
        m.setenv("CSGCHECK_POVRAY", str(tmp_path / "no-such-povray"))
        with pytest.raises(process.ToolMissingError, match="Debian package povray"):
            povray.run_povray("#version 3.7;", (8, 8), "x")
    with pytest.raises(process.ToolError, match=r"povray failed on broken: exit code 1") as info:
        povray.run_povray("#version 3.7;\nsphere { <0,0,0> 1 pigment { rgb 1 } }\nthis is not sdl\n", (8, 8), "broken")
    assert "Parse Error" in str(info.value)
    hang = tmp_path / "hang.sh"
    hang.write_text("#!/bin/sh\nsleep 30\n")
    hang.chmod(0o755)
    with monkeypatch.context() as m:
        m.setenv("CSGCHECK_POVRAY", str(hang))
        with pytest.raises(process.ToolError, match="timed out after 1 s"):
            povray.run_povray("#version 3.7;", (8, 8), "x", timeout=1)
    with pytest.raises(process.ToolError, match="blank image|empty result"):
        openscad.run_openscad(
            "difference() { cube(1); cube(3, center=true); }", "out.png", "empty", ["--imgsize=32,32"]
        )
    with pytest.raises(process.ToolError, match="openscad failed on typo: exit code 1"):
        openscad.run_openscad("cube(1;", "out.png", "typo", ["--imgsize=32,32"])


def test_tessellation_meets_the_pixel_tolerance():
    s = scenes.load("features")
    for tol in (1.0, 0.25, 0.05):
        tess = [t for t in mesh.build(s, tol_px=tol, size=SIZE).tessellation if t is not None]
        assert tess and all(t.deviation_px <= tol for t in tess)
        # not more than needed: half the segments would break the tolerance
        assert any(t.deviation_px > tol / 8 for t in tess)


def test_png_codec_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    for dtype in (np.uint8, np.uint16):
        img = rng.integers(0, np.iinfo(dtype).max, (7, 9, 3), dtype=dtype)
        images.write(tmp_path / "x.png", img)
        assert np.array_equal(images.read(tmp_path / "x.png")[..., :3], img)


@pytest.mark.parametrize("name", ["goruntu1", "features"])
def test_povray_frames_of_one_run_are_the_pictures_of_separate_runs(name):
    s = scenes.load(name)
    sources = [pov.translate(s, "id", SIZE, 1e-3).text, pov.translate(s, "shaded", SIZE, 1e-3).text]
    frames = povray.run_povray_frames(sources, SIZE, name)
    alone = [povray.run_povray(text, SIZE, name) for text in sources]
    assert len(frames) == 2
    for framed, run in zip(frames, alone, strict=True):
        assert np.array_equal(framed.image, run.image)
        assert framed.trace_seconds is not None
    assert not np.array_equal(frames[0].image, frames[1].image)  # each frame its own source
    # the adapter's one run gives the same ID map and picture
    out = povray.PovRay().render(s, RenderRequest(size=SIZE, nudge=1e-3))
    assert np.array_equal(out.ids, pov.decode_ids((alone[0].image >> 8).astype(np.uint8)))
    assert np.array_equal(out.colour, alone[1].image.astype(np.float32) / 65535.0)


def test_a_broken_frame_fails_the_run():
    good = "#version 3.7;\ncamera { location <0,0,-5> look_at 0 }\nsphere { 0, 1 pigment { rgb 1 } }\n"
    with pytest.raises(process.ToolError, match="povray failed on broken"):
        povray.run_povray_frames([good, good + "this is not sdl\n"], (8, 8), "broken")
