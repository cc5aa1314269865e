"""Differential fuzzing on a real Dask LocalCluster (csgcheck/harness/fuzz/campaign.py): the same seed gives the
same scenes whatever the workers; a fault planted in the reference is found and reduced to a
scene of at most three primitives; fuzz and report run on a two-worker cluster; a worker
killed mid-run loses no scene. The generator's scenes are valid and varied."""

from __future__ import annotations

import collections
import dataclasses
import json
import os
import signal
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from csgcheck import scenes
from csgcheck.harness.cli import main
from csgcheck.harness.fuzz import campaign as fuzz
from csgcheck.harness.fuzz import generate, reduce
from csgcheck.harness.renderers import ExternalRenderer, Reference
from csgcheck.reference_renderer.raycast import Program
from csgcheck.scenes.model import CsgLine

from .test_external_renderer import SELF

SIZE = (32, 20)
#: The reference through the contract, clean (csgcheck render, its generic program: a new
#: scene needs no build).
CLEAN = ExternalRenderer("clean", (*SELF, "--program", "auto"), "linear")


@pytest.fixture(scope="module")
def client():
    from dask.distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0")
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


def _options(**changes) -> fuzz.FuzzOptions:
    base = fuzz.FuzzOptions(
        seed=5,
        count=8,
        renderers=(Reference(program=Program.AUTO),),
        generator=generate.GeneratorOptions(size=SIZE),
        metamorphic=False,
        reduce_budget=0,
    )
    return dataclasses.replace(base, **changes)


def test_generated_scenes_are_valid_and_cover_the_format():
    kinds, ops, specials = collections.Counter(), collections.Counter(), 0
    rdepths, windows, checkers, lamps, scales = set(), 0, 0, set(), []
    for i in range(300):
        s = generate.generate(11, i)
        assert scenes.read_text(scenes.write_text(s)) == s  # what every renderer reads back
        kinds.update(p.kind for p in s.primitives)
        ops.update(line.op for line in s.csg)
        rdepths.add(s.environment.rdepth)
        lamps.add(len(s.lamps))
        windows += s.resolution.xrange != (0.0, 1.0)
        checkers += any(m.texture == "CHECKER" for m in s.materials)
        scales.append(max(abs(c) for c in s.observer.obspos))
        specials += len(s.primitives) > 8
    assert set(kinds) == {"SPHERE", "BOX", "CONE", "CYLINDER", "GROUND", "PLANE", "POLYGON"}
    assert set(ops) == {"+", "*", "-"} and rdepths == {1, 2, 3, 4} and lamps == {1, 2, 3}
    assert windows >= 5 and checkers > 30 and specials > 0
    assert max(scales) / min(scales) > 1e9  # scales over twelve orders of magnitude
    assert generate.generate(11, 7) == generate.generate(11, 7) != generate.generate(12, 7)


def test_the_same_seed_gives_the_same_scenes_on_one_and_two_workers(tmp_path, client):
    options = _options()
    two = fuzz.run(options, tmp_path / "two", client=client)
    one = fuzz.run(options, tmp_path / "one", workers=1)
    assert two.workers == 2 and one.workers == 1
    assert one.digests == two.digests and [i for i, _ in one.digests] == list(range(8))
    lines = [json.loads(x) for x in (tmp_path / "one" / "scenes.jsonl").read_text().splitlines()]
    assert sorted(x["index"] for x in lines) == list(range(8))
    assert json.loads((tmp_path / "two" / "findings.json").read_text())["scenes"] == 8


def test_with_pov_ray_a_worker_runs_three_scenes_at_once_and_finds_what_one_at_a_time_finds(tmp_path, client):
    """POV-Ray's run is mostly its own waiting, so an embedded engine's worker runs three
    scenes at once beside it (fuzz.threads_per_worker; 1.27 -> 3.85 scenes/s on 2
    workers): the same scenes and the same findings as workers of one thread each, here
    with the reference's shadows left out so that there is something to find."""
    from csgcheck.harness.renderers import PovRay

    options = _options(seed=4, count=6, renderers=(Reference(program=Program.AUTO), PovRay()))
    options = dataclasses.replace(options, faults=frozenset({"no-shadows"}))
    assert fuzz.threads_per_worker(options.renderers) == 3
    assert fuzz.threads_per_worker(_options().renderers) == 1
    at_once = fuzz.run(options, tmp_path / "at-once", workers=1)
    in_turn = fuzz.run(options, tmp_path / "in-turn", client=client)
    assert (at_once.workers, at_once.threads, in_turn.threads) == (1, 3, 2)
    assert at_once.digests == in_turn.digests and at_once.scenes == 6
    assert at_once.findings.keys() == in_turn.findings.keys()
    assert any("/ref/pov/shading/" in f"/{key}/" for key in at_once.findings), at_once.findings.keys()
    on_disk = json.loads((tmp_path / "at-once" / "findings.json").read_text())
    assert (on_disk["workers"], on_disk["threads"]) == (1, 3)


def test_a_fault_planted_in_the_reference_is_found_and_reduced(tmp_path, client):
    """The reference with its shadows left out against itself, clean, through the renderer
    contract: the first finding is the fault's, and it reduces to at most three primitives."""
    options = _options(
        seed=3,
        count=100,
        renderers=(Reference(program=Program.AUTO), CLEAN),
        faults=frozenset({"no-shadows"}),
        reduce_budget=40,
        stop_after=1,
    )
    result = fuzz.run(options, tmp_path / "f", client=client)
    assert result.scenes <= 100 and result.findings
    (entry,) = result.findings.values()
    assert entry["signature"][:3] == ["flag", "ref/clean", "shading"], entry
    assert entry["primitives_after"] <= 3, entry
    folder = tmp_path / "f" / entry["folder"]
    small = scenes.read(folder / "reduced.rt")
    assert len(small.primitives) == entry["primitives_after"] and small.lamps
    assert (folder / "index.html").is_file() and (folder / "original.rt").is_file()
    on_disk = json.loads((tmp_path / "f" / "findings.json").read_text())
    assert on_disk["findings"][0]["key"] == entry["key"]


def test_a_killed_worker_loses_no_scene(tmp_path, client):
    pids = list(client.run(os.getpid).values())
    killed = []

    def kill_one(result: fuzz.FuzzResult) -> None:
        if result.scenes == 1 and not killed:
            os.kill(pids[0], signal.SIGKILL)  # the nanny starts a new worker; its tasks go elsewhere
            killed.append(pids[0])

    result = fuzz.run(_options(seed=9, count=10), tmp_path / "k", client=client, progress=kill_one)
    assert killed and result.scenes == 10
    assert [i for i, _ in result.digests] == list(range(10))
    client.wait_for_workers(2, timeout=60)


def test_report_runs_on_the_cluster(tmp_path, client, capsys):
    out = tmp_path / "rep"
    args = ["report", "goruntu2", "features", "--size", "48x30", "--renderers", "ref,mesh", "-o", str(out)]
    assert main([*args, "--scheduler", client.scheduler.address]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert [s["scene"] for s in summary["scenes"]] == ["goruntu2", "features"]
    assert (out / "goruntu2" / "index.html").is_file()
    assert main([*args, "--scheduler", "tcp://127.0.0.1:9"]) == 2
    assert "cannot reach it" in capsys.readouterr().err


def test_reduction_edits_keep_scenes_valid():
    s = scenes.load("goruntu2")
    small = reduce.drop_primitive(s, s.primitive_index("P2"))
    assert "P2" not in {p.name for p in small.primitives}
    assert scenes.read_text(scenes.write_text(small)) == small  # its CSG lines still form a forest
    collapsed = reduce.collapse(s, "C3", keep_left=True)  # the nose P4 * P5 -> P4
    assert "P5" not in {p.name for p in collapsed.primitives}
    assert CsgLine("P4", "P", "P5", "P", "*", "C3") not in collapsed.csg
    assert scenes.read_text(scenes.write_text(collapsed)) == collapsed
    assert reduce.round_numbers(s, 2).observer.obspos == (450.0, -850.0, 300.0)
    assert reduce.round_numbers(s, 1).observer.obspos == (400.0, -800.0, 300.0)  # half to even
    # a reduction keeps only what holds: here "has a sphere", down to one sphere
    r = reduce.reduce(s, lambda c: any(p.kind == "SPHERE" for p in c.primitives), budget=100)
    assert [p.kind for p in r.scene.primitives] == ["SPHERE"] and r.checks <= 100


def test_fuzz_finding_a_csg_result_that_is_empty_shows_nothing_everywhere():
    """Found by fuzzing (seed 1, scene 6: two cones and the ground, intersected, are empty):
    the reference shows nothing, OpenSCAD writes a blank preview with exit code 0, and neither
    is wrong. The harness had called the blank preview a failed render and the reference's
    empty picture implausible (it required the ground's side of the horizon)."""
    from csgcheck.harness.judge import plausibility
    from csgcheck.harness.judge.compare import compare
    from csgcheck.scenes.request import RenderRequest

    s = generate.generate(1, 6)
    assert [line.op for line in s.csg] == ["*", "*"] and plausibility.union_reachable(s) == set()
    cmp = compare(s, RenderRequest(size=(48, 30)), ["ref", "scad"])
    assert not (cmp.ref.ids >= 0).any()
    assert cmp.failures == {} and cmp.flags == [] and cmp.outputs["scad"].timings["blank"]
    g2 = scenes.load("goruntu2")
    reachable = {g2.primitives[i].name for i in plausibility.union_reachable(g2)}
    assert {"P7", "P10"} <= reachable  # the hat and the ground, joined by unions
    assert not {"P1", "P2", "P3", "P6"} & reachable  # the head is carved, the eyes and the mouth subtracted


def test_fuzz_finding_a_window_is_compared_inside_it():
    """Found by fuzzing (seed 1, scene 3, XRANGE 0.45 0.86, YRANGE 0.37 0.64): the reference
    traces only the window, POV-Ray, OpenSCAD and the mesh draw the whole frame, and the whole
    frame outside the window was flagged. Every picture is now seen through the window."""
    from csgcheck.harness.judge.compare import compare
    from csgcheck.scenes.request import RenderRequest

    s = generate.generate(1, 3)
    assert s.resolution.xrange != (0.0, 1.0)
    cmp = compare(s, RenderRequest(size=(96, 60)), ["ref", "pov", "mesh"])
    assert cmp.failures == {} and [f.to_json() for f in cmp.unexplained] == []
    assert (cmp.outputs["pov"].ids[:, :40] == -1).all()  # left of XRANGE's 0.45: nothing


def test_fuzz_finding_a_polygon_povray_drops_is_predicted_not_implausible():
    """Found by fuzzing (seed 1, scene 26: a polygon at coordinates near 1e6, POV-Ray's only
    visible primitive): POV-Ray calls the polygon non-coplanar and draws nothing. The region
    is predicted (tests/test_limits.py reproduces the limit with POV-Ray alone), and an empty
    POV-Ray picture is not implausible where all the reference shows is that polygon."""
    from csgcheck.harness.judge.compare import compare
    from csgcheck.harness.renderers import povray_limits
    from csgcheck.scenes.request import RenderRequest

    s = generate.generate(1, 26)
    (polygon,) = [p for p in s.primitives if p.kind == "POLYGON"]
    assert povray_limits.pov_polygon_degenerate(polygon.vertices)
    cmp = compare(s, RenderRequest(size=(96, 60)), ["ref", "pov"])
    assert not (cmp.outputs["pov"].ids >= 0).any() and (cmp.ref.ids >= 0).any()
    assert [f.to_json() for f in cmp.unexplained] == []
    assert povray_limits.PovLimit.POV_POLYGON_DEGENERATE in {p.limit for p in cmp.predictions}


CASES = Path(__file__).resolve().parent / "fuzz_cases"


@pytest.mark.parametrize("path", sorted(CASES.glob("slab_*.rt")), ids=lambda p: p.stem)
def test_fuzz_finding_a_half_space_slab_is_predicted_where_it_leaves_the_half_space(path):
    """Found by fuzzing: the mesh and OpenSCAD stand in for a PLANE or the ground with a
    finite slab (a square about the eye's foot, twice the scene's size deep), and the far band
    covered only where the visible half-space itself lay beyond the slab's reach. A ray that
    passes through a part of any half-space its slab leaves out (a subtrahend's slab ending
    first, an eye deep inside the half-space) may show anything: those pixels are predicted
    from the slabs' own geometry (regions.slab_band), and the reduced scenes agree."""
    from csgcheck.harness.judge.compare import compare
    from csgcheck.scenes.request import RenderRequest

    s = scenes.read(path)
    cmp = compare(s, RenderRequest(), ["ref", "mesh", "scad"])
    assert cmp.failures == {}
    assert [f.to_json() for f in cmp.unexplained if f.renderer in ("mesh", "scad")] == []
    assert any(c.predicted_share > 0 for c in cmp.classification.values())  # the band is used


def test_a_scheduler_without_workers_is_said_so_not_waited_on_in_silence(tmp_path):
    """Issue 23: ``fuzz --scheduler`` of a scheduler with no worker waited without a word."""
    import subprocess
    import sys
    import time

    from dask.distributed import LocalCluster

    from .conftest import ROOT

    with LocalCluster(n_workers=0, processes=False, protocol="tcp", host="127.0.0.1", dashboard_address=None) as c:
        cmd = [sys.executable, "-m", "csgcheck", "fuzz", "--count", "1", "--scheduler", c.scheduler_address]
        proc = subprocess.Popen([*cmd, "-o", str(tmp_path / "f")], cwd=ROOT, stderr=subprocess.PIPE, text=True)
        try:
            line = proc.stderr.readline()  # the run waits for a worker after saying so
            assert "has no worker yet; waiting for one" in line and c.scheduler_address in line
            time.sleep(1)
            assert proc.poll() is None
        finally:
            proc.kill()
            proc.wait()


def test_the_fuzz_index_lists_a_finding_with_commands_that_reproduce_it(tmp_path, client):
    """Issue 24: DIR/index.html lists every finding with its seed and scene index, legible
    pictures, a link to its page and two commands (the scene again by ``fuzz --index``, the
    reduced scene by ``compare``), and each command shows the finding again."""
    import html
    import re
    import shlex

    from PIL import Image

    from csgcheck.harness.renderers import MeshCaster

    options = _options(
        renderers=(Reference(program=Program.AUTO), MeshCaster()),
        faults=frozenset({"swap-union-intersection"}),
        reduce_budget=5,
        stop_after=1,
    )
    out = tmp_path / "f"
    result = fuzz.run(options, out, client=client)
    (entry,) = result.findings.values()
    page = (out / "index.html").read_text()
    assert html.escape(entry["key"]) in page and "finished" in page
    assert f"seed 5, scene index {entry['index']}" in page
    assert f'href="./{entry["folder"]}/index.html"' in page and (out / entry["folder"] / "index.html").is_file()
    pictures = re.findall(r'<img src="\./[^/"]+/(preview-[^"]+\.png)"', page)
    assert len(pictures) == 3  # the reference's colour, both ID maps (the mesh has no colour)
    for name in pictures:
        assert Image.open(out / entry["folder"] / name).width >= 320  # enlarged from 32 px wide
    again, reduced = (html.unescape(c) for c in re.findall(r'<pre class="cmd">(.*?)</pre>', page, re.S))
    assert again == entry["reproduce"] and f"--seed 5 --index {entry['index']}" in again
    assert main([*shlex.split(again)[1:], "--scheduler", client.scheduler.address]) == 1
    rerun = json.loads((out / "repro" / f"5-{entry['index']}" / "findings.json").read_text())
    assert entry["key"] in {f["key"] for f in rerun["findings"]}
    assert reduced == entry["reproduce_reduced"] and reduced.startswith("csgcheck compare ")
    assert main(shlex.split(reduced)[1:]) == 1  # the reduced scene's unexplained flag


@settings(max_examples=2000, deadline=None, database=None)
@example(seed=3316)  # four vertices rounded onto one line: a POLYGON the reader refuses (issue 43)
@example(seed=9311)
@given(seed=st.integers(0, 2**63 - 1))
def test_a_drawn_polygon_always_encloses_an_area(seed):
    from csgcheck.scenes.rt_reader import POLYGON_PLANARITY

    p = generate._Draw(np.random.default_rng(seed), generate.GeneratorOptions()).primitive("POLYGON", "M")
    v = np.array(p.vertices, float)
    newell = sum(np.cross(a, b) for a, b in zip(v, np.roll(v, -1, axis=0)))
    size = max(np.linalg.norm(v - v[0], axis=1))
    assert np.linalg.norm(newell) > POLYGON_PLANARITY * size**2


@settings(max_examples=150, deadline=None, database=None)
@given(seed=st.integers(0, 2**63 - 1), index=st.integers(0, 10**6))
def test_every_scene_the_generator_writes_passes_validate(seed, index):
    """Issue 43: the generator never emits a scene that ``csgcheck validate`` (the strict
    reader) refuses: ``generate`` reads its own ``.RT`` text back and raises if not."""
    s = generate.generate(seed, index)
    assert scenes.read_text(scenes.write_text(s), s.name) == s


def test_a_run_without_seed_draws_a_fresh_one_and_prints_it(tmp_path, capsys):
    """Issue 43: a run finds what no earlier run looked at (``make validate`` keeps its fixed
    seed); the seed is printed first, so the run can be made again, and ``--index`` alone,
    which names a scene of some seed, is refused."""
    out = tmp_path / "run"
    assert main(["fuzz", "--count", "1", "--renderers", "ref", "--size", "24x15", "-o", str(out)]) in (0, 1)
    first = capsys.readouterr().out.splitlines()[0]
    seed = int(first.split()[1])
    assert first == f"seed {seed} (drawn at random; --seed {seed} makes this run again)"
    assert f'"seed": {seed}' in (out / "findings.json").read_text() or str(seed) in (out / "index.html").read_text()
    assert main(["fuzz", "--index", "3", "-o", str(tmp_path / "x")]) == 2
    assert "give its --seed S too" in capsys.readouterr().err
