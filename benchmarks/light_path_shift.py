"""How far a light-path edge lies between two renderers (issue 22): the sample shift the
light-path evidence needs, measured.

Over random scenes (``csgcheck.harness.fuzz.generate``, seed 4242 by default, which no test uses) each
scene is compared with POV-Ray as the harness does; wherever the judge reaches the
light-path band, each disagreeing pixel on it is re-rendered with the reference's samples
moved by 1/16, 1/8, 1/4, 1/2 and 1 px (eight directions each,
``csgcheck.harness.judge.compare._light_path_edges``) and counted at the smallest shift that shows
POV-Ray's colour there ("none" where none does). The same is done for the planted edge
faults (a shadow's or a reflection's edge moved 1 or 2 px) against the clean reference:
the shift the evidence may use is one that covers the clean scenes' pixels and leaves
the faults' pixels open.

Usage: ``.venv/bin/python benchmarks/light_path_shift.py [--scenes N] [--seed S] [--size WxH]``
(about 10 s a scene at 160x100 on this 2-core machine).
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


RADII = (1 / 16, 1 / 8, 1 / 4, 1 / 2, 1.0)


def smallest_shifts(cmp, case, edges=None) -> Counter:
    """Per disagreeing pixel of ``case`` on the light-path band, the smallest radius of
    :data:`RADII` whose moved renders show its colour (``edges``: the judge's
    ``_light_path_edges``, the original where it is being recorded)."""
    from csgcheck.harness.judge import compare as judge

    edges = edges or judge._light_path_edges

    counts: Counter = Counter()
    rest = case.rest.copy()
    start = int((rest & judge.light_path_band(cmp.ref.path, cmp.ref.ids)).sum())
    for radius in RADII:
        saved, judge.LIGHT_PATH_SHIFT_PX = judge.LIGHT_PATH_SHIFT_PX, radius
        try:
            found, _ = edges(cmp, judge.ColourCase(case.colour, case.ids, rest, case.base, case.changes))
        finally:
            judge.LIGHT_PATH_SHIFT_PX = saved
        counts[radius] += int(found.sum())
        rest = rest & ~found
    counts["none"] = start - sum(counts.values())
    return counts


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenes", type=int, default=40)
    p.add_argument("--seed", type=int, default=4242)
    p.add_argument("--size", default="160x100")
    args = p.parse_args(argv)
    size = tuple(int(v) for v in args.size.split("x"))

    from csgcheck.harness.fuzz import generate
    from csgcheck.harness.judge import compare as judge
    from csgcheck.harness.renderers import RenderCache
    from csgcheck.harness.renderers.predictor import ColourCase, differ
    from csgcheck.reference_renderer.faults import EDGE_FAULTS
    from csgcheck.scenes.request import RenderRequest

    clean: Counter = Counter()
    faults: dict[str, Counter] = {f: Counter() for f in EDGE_FAULTS}
    original = judge._light_path_edges

    def recording(cmp, case):
        clean.update(smallest_shifts(cmp, case, original))
        return original(cmp, case)

    judge._light_path_edges = recording
    try:
        for index in range(args.scenes):
            scene = generate.generate(args.seed, index)
            cmp = judge.compare(scene, RenderRequest(size=size), ["ref", "pov"], cache=RenderCache())
            off = ~judge.edge_band(cmp.ref.ids)
            for fault in EDGE_FAULTS:
                other = cmp.reference(faults={fault})
                rest = differ(cmp.ref.colour, other.colour) & off & (other.ids == cmp.ref.ids)
                if rest.any():
                    faults[fault].update(
                        smallest_shifts(cmp, ColourCase(other.colour, other.ids, rest, cmp.ref.colour), original)
                    )
    finally:
        judge._light_path_edges = original

    def row(label: str, counts: Counter) -> str:
        total = sum(counts.values()) or 1
        cells = "".join(f"{100 * counts[r] / total:>9.1f}" for r in (*RADII, "none"))
        return f"{label:<22}{sum(counts.values()):>8}{cells}"

    print(f"light-path shift: {args.scenes} scenes of seed {args.seed} at {args.size}, against POV-Ray")
    print(f"{'pixels on the band':<22}{'count':>8}" + "".join(f"{f'{r:g} px':>9}" for r in RADII) + f"{'none':>9}")
    print(row("clean, POV-Ray", clean))
    for fault, counts in faults.items():
        print(row(fault, counts))
    return 0


if __name__ == "__main__":
    sys.exit(main())
