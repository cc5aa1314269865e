"""Faults planted in the whole pipeline (issue 39, 5): the translators, the adapters, the mesh
builder and the importer, each caught by a check of what its stage hands on against something
that stage did not produce (csgcheck/harness/studies/pipeline.py), and ``csgcheck selftest``
prints their table by stage."""

from __future__ import annotations

from csgcheck import scenes
from csgcheck.harness.cli import main
from csgcheck.harness.judge.compare import compare
from csgcheck.harness.renderers import RenderCache
from csgcheck.harness.studies import pipeline
from csgcheck.scenes.request import RenderRequest


def test_every_stage_s_fault_is_caught_where_it_shows_and_the_clean_pipeline_passes():
    """On goruntu2 at 320x200: the clean renderers have no unexplained flag (so a flag is the
    fault's), every planted stage fault changes what its stage hands on and is flagged
    against that stage's renderer (the importer's against its witness), each stage at least
    once."""
    s = scenes.load("goruntu2")
    cache = RenderCache()
    clean = compare(s, RenderRequest(size=(320, 200)), ["ref", "pov", "scad", "mesh"], cache=cache)
    assert not clean.unexplained, [f.detail for f in clean.unexplained]
    rows = pipeline.run(s, pipeline.STAGE_FAULTS, (320, 200), cache=cache)
    assert [r.fault for r in rows] == [f.name for f in pipeline.STAGE_FAULTS]
    assert all(r.relevant and r.caught for r in rows), [pipeline.describe(r) for r in rows]
    assert {r.stage for r in rows} == set(pipeline.Stage)
    kinds = {r.fault: r.kinds for r in rows}
    assert "tessellation" in kinds["mesh-fewer-segments"]  # no pixel shows it: the allowance check does
    assert "region" in kinds["import-radius"]  # the witness's depth


def test_selftest_prints_the_pipeline_s_table(capsys):
    code = main(["selftest", "features", "--faults", "pov-ids-swapped,mesh-sphere-larger", "--size", "160x100"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "faults planted in the rest of the pipeline, by stage:" in out
    assert "adapter      1 of 1 caught where they show" in out and "mesh builder 1 of 1 caught" in out
    assert "2 of 2 planted faults caught" in out
