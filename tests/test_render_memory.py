"""Memory is estimated and checked before anything is allocated (issue 9): a render past
the limit fails at once with the estimate in the message; the AOV arrays exist only when
asked for; the span scratch of a large tree is bounded by launching in runs."""

from __future__ import annotations

import dataclasses
import tracemalloc

import numpy as np
import pytest

from csgcheck import scenes
from csgcheck.reference_renderer import program, raycast, render
from csgcheck.scenes.request import RenderRequest
from tests.test_deep_trees import chain_scene


def _huge() -> scenes.Scene:
    s = scenes.load("goruntu1")
    return dataclasses.replace(s, resolution=dataclasses.replace(s.resolution, xres=16384, yres=16384))


def test_estimate_counts_colour_and_aovs():
    packed = program.pack(_huge())
    px = 16384 * 16384
    assert raycast.estimate_memory(packed, aovs=False) == px * 12 + raycast.FIXED_BYTES
    assert raycast.estimate_memory(packed, aovs=True) == px * 40 + raycast.FIXED_BYTES  # the path AOV too


def test_render_past_the_limit_fails_before_allocating():
    tracemalloc.start()
    try:
        want = r"16384x16384 with AOVs needs about 10\.\d\d GiB.*--max-memory"
        with pytest.raises(program.ResourceError, match=want):
            render(_huge(), max_memory=2 << 30)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 64 << 20, f"{peak / 2**20:.0f} MiB were allocated before the refusal"


def test_default_limit_is_half_the_machine():
    import os

    assert raycast.default_max_memory() == os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") // 2


def test_aovs_only_when_asked():
    s = scenes.load("goruntu2")
    plain = render(s, RenderRequest(size=(64, 40), aovs=False))
    assert plain.ids is None and plain.surface is None and plain.depth is None and plain.normal is None
    full = render(s, RenderRequest(size=(64, 40)))
    assert np.array_equal(plain.colour, full.colour)
    assert full.ids.shape == (40, 64)


def test_span_scratch_is_launched_in_runs(monkeypatch):
    """With a scratch budget of a few rays the chain renders in many small launches, and
    draws the same picture."""
    s = chain_scene(300)
    whole = render(s, RenderRequest(size=(48, 30), precision="fp32"))
    packed = program.pack(s, RenderRequest(size=(48, 30)))
    assert packed.scratch_bytes > 0
    monkeypatch.setattr(raycast, "SCRATCH_BUDGET", 7 * packed.scratch_bytes)
    assert raycast._scratch_pixels(packed, 48 * 30) == 7
    pieces = render(s, RenderRequest(size=(48, 30), precision="fp32"))
    assert np.array_equal(whole.ids, pieces.ids)
    assert np.array_equal(whole.colour, pieces.colour)


@pytest.mark.parametrize("bits", [8, 16])
@pytest.mark.parametrize("height", [1, 255, 256, 700])
def test_png_written_band_by_band_is_the_whole_picture(tmp_path, bits, height):
    """images.write_colour (render's writer, one band of rows at a time) gives the pixels of
    quantize + encode, in a file Pillow reads too."""
    from PIL import Image

    from csgcheck.scenes import images

    rng = np.random.default_rng(height)
    colour = (rng.random((height, 37, 3)) * 1.2 - 0.1).astype(np.float32)
    path = tmp_path / "c.png"
    images.write_colour(path, colour, bits)
    assert np.array_equal(images.read(path), images.quantize(colour, bits))
    with Image.open(path) as im:
        assert im.size == (37, height)


def test_compare_of_a_huge_scene_is_refused_before_rendering(tmp_path):
    """Issue 9 case 2 through the CLI: XRES = YRES = 16384 used to make compare allocate
    gigabytes before failing; now one line and exit 2, checked before anything renders."""
    import subprocess
    import sys

    path = tmp_path / "huge.rt"
    scenes.write(_huge(), path)
    proc = subprocess.run(
        [sys.executable, "-m", "csgcheck", "compare", str(path), "--renderers", "ref,pov"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and "comparing at 16384x16384 needs about 200.00 GiB" in proc.stderr
    assert "Traceback" not in proc.stderr
