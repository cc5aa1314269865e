"""The importer witnessed (issue 39, 4): an imported model is checked against OpenSCAD's own
evaluation of the original model, its CGAL mesh (``openscad -o model.stl``) cast from the
scene's camera, in silhouette and depth (csgcheck/harness/judge/witness.py). An importer fault
is drawn alike by every renderer of the imported scene, so before only unit tests caught
one; now compare does, naming the model's node. The models are this file's own."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from csgcheck import scenes
from csgcheck.harness.judge.compare import compare
from csgcheck.harness.judge.flags import Status, Verdict
from csgcheck.harness.renderers import openscad
from csgcheck.scenes.request import RenderRequest

ROOT = Path(__file__).resolve().parent.parent

#: A bracket: a hub drilled and dished, an arm turned 35 degrees, a peg tilted off it.
BRACKET = """\
difference() {
  union() {
    cylinder(h = 12, r = 14, $fn = 48);
    rotate([0, 0, 35]) translate([0, -4, 0]) cube([46, 8, 8]);
    rotate([0, 0, 35]) translate([44, 0, 4]) rotate([70, 0, 20]) cylinder(h = 22, r = 3.5, $fn = 24);
  }
  translate([0, 0, -1]) cylinder(h = 14, r = 6, $fn = 32);
  translate([0, 0, 12]) sphere(r = 7.5, $fn = 40);
}
"""

#: Two spheres and a cone at another scale and offset, under OpenSCAD's default faceting.
PAWN = """\
translate([1200, -800, 40]) scale(0.02) union() {
  sphere(r = 300);
  translate([0, 0, 420]) sphere(r = 180);
  translate([0, 0, -500]) cylinder(h = 500, r1 = 420, r2 = 120);
}
"""


@pytest.fixture(scope="module")
def models(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("models")
    out = {}
    for name, text in (("bracket", BRACKET), ("pawn", PAWN)):
        out[name] = folder / f"{name}.scad"
        out[name].write_text(text)
    return out


def _witness_flags(cmp):
    return [f for f in cmp.flags if f.renderer == openscad.ModelWitness.name]


@pytest.mark.parametrize("name", ["bracket", "pawn"])
def test_a_model_imported_right_agrees_with_openscad_s_own_mesh(models, name):
    """Clean: no witness flag, and what the witness compared is in the summary."""
    scene, witnesses = openscad.scene_and_witnesses(str(models[name]))
    cmp = compare(scene, RenderRequest(), ["ref", "mesh"], witnesses=witnesses)
    assert not _witness_flags(cmp), [f.detail for f in _witness_flags(cmp)]
    figures = cmp.to_json()["witnesses"][openscad.ModelWitness.name]
    assert figures["coverage"]["checked"] and figures["coverage"]["share"] > 0.5
    assert figures["silhouette_differs"] + figures["depth_differs"] < 0.001 * figures["coverage"]["shown"]
    assert cmp.status in (Status.AGREE, Status.EXPLAINED)


@pytest.mark.parametrize("fault", ["import-angles", "import-radius"])
def test_an_importer_fault_is_caught_by_compare_naming_the_node(models, fault):
    """The bracket imported with a planted importer fault: the reference and the mesh draw
    the faulty scene alike (they agree), the witness does not; its flags name the nodes by
    their line and column in OpenSCAD's CSG export; the command exits 1."""
    path = models["bracket"]
    scene, witnesses = openscad.scene_and_witnesses(str(path), frozenset({fault}))
    cmp = compare(scene, RenderRequest(), ["ref", "mesh"], witnesses=witnesses)
    assert not [f for f in cmp.unexplained if f.renderer == "mesh"]  # the renderers cannot see it
    bad = [f for f in _witness_flags(cmp) if f.verdict is Verdict.UNEXPLAINED]
    assert bad and cmp.status is Status.UNEXPLAINED
    assert any(re.search(r"[A-Z]\d+ \(bracket\.scad \(OpenSCAD's CSG export\):\d+:\d+\)", f.detail) for f in bad)
    proc = subprocess.run(
        [sys.executable, "-m", "csgcheck", "compare", str(path), "--renderers", "ref", "--import-fault", fault],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=600,
    )
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "OpenSCAD's own mesh of the model" in proc.stdout


def test_an_imported_scene_is_witnessed_by_its_model_by_default(models, tmp_path):
    """``csgcheck import`` writes the model's path in the scene's header; comparing the scene
    then witnesses it by default: as imported it agrees, and with a primitive edited since it
    is flagged (the scene is no longer the model)."""
    from csgcheck.harness.cli import main

    out = tmp_path / "pawn.rt"
    assert main(["import", str(models["pawn"]), "-o", str(out)]) == 0
    assert re.search(r"^# model: .*pawn\.scad \(meant\)$", out.read_text(), re.M)
    scene, witnesses = openscad.scene_and_witnesses(str(out))
    assert [w.name for w in witnesses] == [openscad.ModelWitness.name]
    cmp = compare(scene, RenderRequest(), ["ref"], witnesses=witnesses)
    assert not _witness_flags(cmp)
    text = out.read_text()
    radius = re.search(r"^SPHERE\nLOC = [^\n]*\nRADIUS = (\S+)$", text, re.M)  # the first sphere's
    edited = tmp_path / "edited" / "pawn.rt"
    edited.parent.mkdir()
    header = re.sub(r"^# model: (\S+)", lambda m: f"# model: ../{m.group(1)}", text, flags=re.M)
    bigger = radius.group(0).replace(f"RADIUS = {radius.group(1)}", f"RADIUS = {1.1 * float(radius.group(1))!r}")
    edited.write_text(header.replace(radius.group(0), bigger, 1))
    scene, witnesses = openscad.scene_and_witnesses(str(edited))
    assert witnesses, "the model's path is relative to the scene's folder"
    cmp = compare(scene, RenderRequest(), ["ref"], witnesses=witnesses)
    assert _witness_flags(cmp) and cmp.status is Status.UNEXPLAINED
    summary = json.loads(json.dumps(cmp.to_json()))
    assert summary["renderers"][openscad.ModelWitness.name]["label"] == openscad.ModelWitness.label


def test_a_scene_of_no_model_has_no_witness():
    scene, witnesses = openscad.scene_and_witnesses("goruntu1")
    assert witnesses == [] and scene == scenes.load("goruntu1")


def test_a_scene_whose_model_no_longer_imports_is_compared_and_its_witness_fails(models, tmp_path):
    """The model changed since the import into something the importer refuses: the scene is
    compared all the same, and the witness's failure is the comparison's (exit 3), saying why."""
    from csgcheck.harness.cli import main

    out = tmp_path / "pawn.rt"
    assert main(["import", str(models["pawn"]), "-o", str(out)]) == 0
    broken = tmp_path / "broken.scad"
    broken.write_text("linear_extrude(3) square(2);\n")
    out.write_text(re.sub(r"^# model: .*$", "# model: broken.scad (meant)", out.read_text(), flags=re.M))
    scene, witnesses = openscad.scene_and_witnesses(str(out))
    cmp = compare(scene, RenderRequest(size=(160, 120)), ["ref", "mesh"], witnesses=witnesses)
    assert cmp.status is Status.FAILED and "linear_extrude" in cmp.failures[openscad.ModelWitness.name]
    assert "mesh" in cmp.classification  # the scene itself was compared
