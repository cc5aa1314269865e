"""The report pages built for looking: a pair view and a compare widget per renderer, ID
differences over a faint scene, numbered flags linked both ways with their crops, colour bars
on every heat map, an index column per renderer in the run (a user's too) with the reasons of
each status, and the overall result as a banner."""

from __future__ import annotations

import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from csgcheck import scenes
from csgcheck.harness.judge.compare import compare
from csgcheck.harness.judge.flags import Category, Diagnosis, Flag, Kind
from csgcheck.harness.renderers import ExternalRenderer
from csgcheck.harness.report import pictures
from csgcheck.harness.report.pages import write_index, write_scene
from csgcheck.scenes.request import RenderRequest

from .contract import SELF_RENDER

#: ``csgcheck render`` through the external-renderer contract, a sphere planted larger: a
#: user's renderer ``myrender`` with colour, IDs and flags of its own.
MYRENDER = (*SELF_RENDER, "--fault", "sphere-larger")


class _Tags(HTMLParser):
    """Every start tag with its attributes."""

    def __init__(self):
        super().__init__()
        self.tags: list[tuple[str, dict[str, str | None]]] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))

    def attr(self, tag: str, name: str) -> list[str]:
        return [a[name] for t, a in self.tags if t == tag and a.get(name) is not None]


def _parse(page: str) -> _Tags:
    parser = _Tags()
    parser.feed(page)
    return parser


@pytest.fixture(scope="module")
def scene_page(tmp_path_factory) -> tuple[Path, str, dict]:
    """goruntu1 at 160x100 against the reference and ``myrender``, written as a scene page."""
    mine = ExternalRenderer("myrender", MYRENDER, "linear", "My renderer")
    cmp = compare(scenes.load("goruntu1"), RenderRequest(size=(160, 100)), ["ref", mine])
    assert cmp.outputs["myrender"].ok, cmp.outputs["myrender"].failure
    assert cmp.flags, "the planted fault must be flagged"
    folder = tmp_path_factory.mktemp("report") / "goruntu1"
    summary = write_scene(cmp, folder)
    return folder, (folder / "index.html").read_text(), summary


def test_every_picture_on_the_scene_page_exists(scene_page):
    folder, page, _ = scene_page
    sources = _parse(page).attr("img", "src")
    assert sources and all((folder / s).is_file() for s in sources), [s for s in sources if not (folder / s).is_file()]


def test_each_renderer_has_a_pair_and_a_compare_widget(scene_page):
    _, page, _ = scene_page
    tags = _parse(page)
    widgets = [a for t, a in tags.tags if t == "figure" and "data-compare" in a]
    assert {w["id"] for w in widgets} == {"pair-renderer-myrender-colour", "pair-renderer-myrender-ids"}
    assert page.count('type="range"') == 2 and page.count(">flicker</button>") == 2
    # colour with colour, IDs with IDs: the widget's two pictures are the pair's
    assert re.search(r'class="a" src="ref\.png".*?class="b" src="renderer-myrender\.png"', page, re.S)
    assert re.search(r'class="a" src="ref_ids\.png".*?class="b" src="renderer-myrender_ids\.png"', page, re.S)
    assert "<script src" not in page and "http" not in page.split("<script>")[-1]  # no library, works from file://


def test_flags_are_linked_both_ways_with_their_crops(scene_page):
    folder, page, summary = scene_page
    tags = _parse(page)
    row_ids = [a["id"] for t, a in tags.tags if t == "tr" and a.get("id", "").startswith("flag-")]
    assert row_ids == [f"flag-{k}" for k in range(1, len(summary["flags"]) + 1)]
    hotspots = [a["href"] for t, a in tags.tags if t == "a" and "hotspot" in (a.get("class") or "")]
    assert hotspots and set(hotspots) <= {f"#{r}" for r in row_ids}
    assert 'id="pictures"' in page and page.count('href="#pictures" title="back to the outlined picture"') == len(
        row_ids
    )
    for k in range(1, len(row_ids) + 1):
        crops = [s for s in tags.attr("img", "src") if s.startswith(f"flag-{k}-")]
        assert set(crops) == {f"flag-{k}-{s}.png" for s in ("ref", "other", "ref-ids", "ids")}
        for c in crops:
            assert Image.open(folder / c).size[0] >= 16


def test_heat_maps_have_colour_bars_and_id_differences_show_the_scene(scene_page):
    folder, page, summary = scene_page
    assert "myrender" in summary["shading"]
    assert page.count('class="bar-gradient"') == 3  # |Δ|, 1 − SSIM, FLIP
    for top in ("≥ 0.1", "≥ 0.5", "≥ 1"):
        assert f">{top}</span>" in page
    diff = np.asarray(Image.open(folder / "renderer-myrender_iddiff.png").convert("RGB")).astype(int)
    grey = round(255 * pictures.FAINT_GREY)
    assert len(np.unique(diff.reshape(-1, 3), axis=0)) > 20  # the scene behind, not flat grey
    assert (np.abs(diff - grey) <= 1).all(axis=2).mean() < 0.9


def test_scene_page_has_no_broken_images_in_chromium(scene_page, tmp_path):
    exe = shutil.which("chromium")
    assert exe, "Debian package chromium is needed (make setup installs it)"
    folder, _, _ = scene_page
    args = [exe, "--headless=new", "--no-sandbox", "--disable-gpu", f"--user-data-dir={tmp_path / 'profile'}"]
    args += ["--virtual-time-budget=5000", "--dump-dom", (folder / "index.html").as_uri()]
    dom = subprocess.run(args, capture_output=True, text=True, timeout=120).stdout
    n = int(re.search(r'data-images="(\d+)"', dom).group(1))
    assert n > 10 and 'data-broken-images="0"' in dom


def _summary(name: str, renderers: dict[str, str], flags: list[dict], status: str) -> dict:
    return {
        "scene": name,
        "status": status,
        "renderers": {r: {"label": label} for r, label in renderers.items()},
        "classification": {r: {"agreement": 0.5999} for r in renderers if r != "ref"},
        "shading": {"pov": {"ssim": 0.62, "flip": 0.3}} if "pov" in renderers else {},
        "flags": flags,
        "failures": {},
        "timings": {"total": 1.0},
        "metamorphic": None,
    }


def _flag(renderer: str, diagnosis: str, verdict: str) -> dict:
    return {"renderer": renderer, "diagnosis": diagnosis, "verdict": verdict, "key": "k", "area": 9}


def test_index_has_a_column_per_renderer_in_the_run_and_the_reasons(tmp_path):
    absolute = "POV-Ray's absolute lengths (the scene rescaled agrees)"
    scenes_ = [
        _summary(
            "g1_scaled_1e4",
            {"ref": "reference", "pov": "POV-Ray"},
            [_flag("pov", absolute, "explained"), _flag("pov", absolute, "explained")],
            "explained",
        ),
        _summary(
            "mine",
            {"ref": "reference", "myrender": "My renderer"},
            [_flag("myrender", "x", "unexplained")],
            "unexplained",
        ),
    ]
    info = {"generated": "now", "tools": "t", "precision": "fp64", "device": "d"}
    result = write_index(tmp_path, scenes_, info)
    page = result.index.read_text()
    headers = re.findall(r"<th>([^<]*)<br><small>ID agreement</small></th>", page)
    assert headers == ["POV-Ray", "My renderer"]
    assert "mesh" not in page and "OpenSCAD" not in page.split("<table")[1].split("</tr>")[0]
    assert page.count("59.990 %") == 2 and "SSIM 0.6200" in page
    assert f'title="{absolute.replace(chr(39), "&#39;")}">POV-Ray&#39;s absolute lengths</li>' in page
    assert page.count("absolute lengths</li>") == 1  # distinct reasons
    assert "unexplained against My renderer" in page
    assert '<div class="banner banner-unexplained">overall: fail' in page and result.exit_code == 1
    assert ">not run<" in page  # a renderer a scene did not run


def test_index_banner_passes_green(tmp_path):
    s = _summary("a", {"ref": "reference", "pov": "POV-Ray"}, [], "agree")
    result = write_index(tmp_path, [s], {"generated": "now", "tools": "t", "precision": "fp64", "device": "d"})
    assert '<div class="banner banner-agree">overall: pass' in result.index.read_text() and result.exit_code == 0


def _flag_at(box: tuple[int, int, int, int]) -> Flag:
    mask = np.zeros((50, 80), bool)
    mask[box[1] : box[3] + 1, box[0] : box[2] + 1] = True
    area = int(mask.sum())
    return Flag(Category.CLASSIFICATION, "pov", Kind.REGION, area, box, diagnosis=Diagnosis.UNEXPLAINED, mask=mask)


def test_flag_numbers_do_not_cover_one_another():
    from PIL import ImageDraw

    img = np.full((50, 80, 3), 0.3)
    flags = [(k, _flag_at((10, 10, 20, 20))) for k in range(1, 6)]  # five flags on the same box
    out = pictures.outline(img, flags, 2, 16)
    assert out.shape == (100, 160, 3)
    draw, font, placed = ImageDraw.Draw(Image.new("RGB", (160, 100))), pictures._font(16), []
    for k, f in flags:
        placed.append(pictures._label(draw, font, str(k), f, 2, (160, 100), placed))
    assert not any(pictures._overlaps(a, b) for i, a in enumerate(placed) for b in placed[i + 1 :])
    assert all(min(x0, y0) >= 0 and x1 <= 160 and y1 <= 100 for x0, y0, x1, y1 in placed)


def test_crops_stay_inside_the_picture_and_show_the_box():
    where = pictures.crop_of((0, 0, 3, 2), (80, 50))
    assert (where.x0, where.y0) == (0, 0) and where.x1 > 4 and where.zoom > 1
    f = _flag_at((70, 40, 79, 49))
    where = pictures.crop_of(f.box, (80, 50))
    assert where.x1 == 80 and where.y1 == 50 and where.x0 < 70
    part = pictures.crop(np.zeros((50, 80, 3)), f, where)
    assert part.shape[:2] == ((where.y1 - where.y0) * where.zoom, (where.x1 - where.x0) * where.zoom)
    assert (part == pictures.VERDICT_COLOURS[f.verdict]).all(axis=2).any()  # the box outlined


def test_colour_bar_matches_the_heat_map():
    bar = pictures.colour_bar(0.1, "|Δ|")
    assert [t for _, t in bar.ticks] == ["0", "0.025", "0.05", "0.075", "≥ 0.1"]
    assert bar.ticks[0][0] == 0 and bar.ticks[-1][0] == 100
    v = np.array([0.0, 1 / 3, 2 / 3, 1.0]) * 0.1
    rgb = np.rint(255 * pictures.heat(v, 0.1)).astype(int)
    for (at, colour), c in zip(pictures.HEAT_STOPS, rgb, strict=True):
        assert f"{colour} {100 * at:.2f}%" in bar.gradient and colour == "#" + "".join(f"{x:02x}" for x in c)
