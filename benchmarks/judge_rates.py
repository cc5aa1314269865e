"""Detection and false-alarm rates of the judge's main thresholds (issue 22).

Over random scenes (``csgcheck.harness.fuzz.generate``, a seed no test uses) each planted fault of the
self-test, the blind-spot faults and the edge-moving faults (a shadow's or a reflection's
edge moved 1 or 2 px) is compared, and so is the clean scene, with each main
threshold of the judge at half, at and at twice its value (the others as they are):

- **false alarms**: the share of clean scenes with an unexplained flag;
- **detection**: the share of (scene, fault) pairs the fault's category is flagged
  unexplained in, among those where the fault changes the picture where some renderer can
  witness it (``csgcheck.harness.studies.selftest``, judged at the shipped thresholds).

A threshold is where it is when halving it raises the false alarms and doubling it loses
detections; the table shows which way each one moves. Renders do not depend on the
thresholds, so each scene's renders are made once and judged again per setting. Scenes run
on Dask (an embedded LocalCluster, or ``--scheduler ADDRESS``), one task per scene.

Usage: ``.venv/bin/python benchmarks/judge_rates.py [--scenes N] [--seed S] [--size WxH]
[--thresholds A,B,...] [--renderers ref,pov,mesh] [--workers N]``. Long: about a minute per
scene and threshold at 80x50 on this 2-core machine; the README's figures say what produced them.
"""

from __future__ import annotations

import argparse
import sys
from contextlib import contextmanager
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

#: The thresholds swept, with the module that defines each (patched wherever it is bound).
THRESHOLDS = {
    "SHADING_THRESHOLD": "csgcheck.harness.judge.flags",
    "MIN_AREA": "csgcheck.harness.judge.flags",
    "SCATTER_RATE": "csgcheck.harness.judge.flags",
    "EDGE_BAND_RATE": "csgcheck.harness.judge.flags",
    "LIGHT_PATH_MIN_REGION": "csgcheck.harness.judge.flags",
    "LIGHT_PATH_SHIFT_PX": "csgcheck.harness.judge.compare",
    "MAX_SHIFT_PX": "csgcheck.harness.judge.silhouette",
    "NUDGE": "csgcheck.harness.judge.diagnose",
    "COINCIDENT_SHARE": "csgcheck.harness.judge.diagnose",
    "RESOLVED_SHARE": "csgcheck.harness.judge.diagnose",
    "TERM_SHARE": "csgcheck.harness.judge.diagnose",
    "SELECTIVE_SHARE": "csgcheck.harness.judge.diagnose",
    "MIN_SHOWN": "csgcheck.harness.judge.plausibility",
    "MAX_STRAY": "csgcheck.harness.judge.plausibility",
}
FACTORS = (0.5, 1.0, 2.0)
#: The validation seed: no test generates from it.
SEED = 90210


@contextmanager
def patched(name: str, value):
    """Every loaded harness module's binding of ``name`` set to ``value`` for the block."""
    mods = [m for k, m in list(sys.modules.items()) if k.startswith("csgcheck.harness") and hasattr(m, name)]
    old = [getattr(m, name) for m in mods]
    for m in mods:
        setattr(m, name, value)
    try:
        yield
    finally:
        for m, v in zip(mods, old, strict=True):
            setattr(m, name, v)


def scaled(name: str, factor: float):
    import importlib

    base = getattr(importlib.import_module(THRESHOLDS[name]), name)
    return max(1, round(base * factor)) if isinstance(base, int) else base * factor


def judge_scene(seed: int, index: int, size, thresholds: list[str], renderers: list[str]) -> dict:
    """One scene's counts: per (threshold, factor), clean scenes with an unexplained flag, and
    faults caught among the relevant ones."""
    from csgcheck.harness.fuzz import generate
    from csgcheck.harness.judge.compare import compare
    from csgcheck.harness.renderers import RenderCache
    from csgcheck.harness.studies import selftest
    from csgcheck.reference_renderer.faults import BLIND_SPOT_FAULTS, EDGE_FAULTS, SELF_TEST_FAULTS
    from csgcheck.scenes.request import RenderRequest

    scene = generate.generate(seed, index)
    cache = RenderCache()
    request = RenderRequest(size=size)
    clean = compare(scene, request, renderers, cache=cache)
    blind = selftest.unwitnessed(clean)
    relevant = []
    for fault in (*SELF_TEST_FAULTS, *BLIND_SPOT_FAULTS, *EDGE_FAULTS):
        # relevant and expected as the self-test judges them
        row = selftest.planted(scene.name, fault, clean.ref, clean.reference(faults={fault}), blind)
        if row.relevant:
            relevant.append((fault, str(row.expected)))
    out = {"scene": index, "relevant": len(relevant), "edges": sum(f in EDGE_FAULTS for f, _ in relevant), "counts": {}}
    for name in thresholds:
        for factor in FACTORS:
            with patched(name, scaled(name, factor)):
                alarm = bool(compare(scene, request, renderers, cache=cache).unexplained)
                caught = edges = 0
                for fault, expected in relevant:
                    cmp = compare(scene, request.replace(faults={fault}), renderers, cache=cache)
                    hit = any(f.category.value == expected for f in cmp.unexplained)
                    caught += hit
                    edges += hit and fault in EDGE_FAULTS
            out["counts"][f"{name}@{factor:g}"] = {"alarm": alarm, "caught": caught, "edges": edges}
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenes", type=int, default=6)
    p.add_argument("--seed", type=int, default=SEED)
    p.add_argument("--size", default="80x50")
    p.add_argument("--thresholds", default=",".join(THRESHOLDS))
    p.add_argument("--renderers", default="ref,pov,mesh")
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--scheduler", default=None)
    args = p.parse_args(argv)
    size = tuple(int(v) for v in args.size.split("x"))
    names = [n for n in args.thresholds.split(",") if n]
    unknown = [n for n in names if n not in THRESHOLDS]
    if unknown:
        print(
            f"judge_rates: unknown threshold {unknown[0]!r}, expected some of {','.join(THRESHOLDS)}", file=sys.stderr
        )
        return 2
    from csgcheck.harness.fuzz.campaign import _client

    client, cluster = _client(args.scheduler, args.workers)
    try:
        futures = [
            client.submit(judge_scene, args.seed, i, size, names, args.renderers.split(","), pure=False)
            for i in range(args.scenes)
        ]
        results = client.gather(futures)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    relevant = sum(r["relevant"] for r in results)
    edges = sum(r["edges"] for r in results)
    print(
        f"judge rates: {args.scenes} scenes of seed {args.seed} at {args.size}, renderers {args.renderers}, "
        f"{relevant} (scene, fault) pairs where the fault shows, {edges} of them edge-moving faults"
    )
    print(f"{'threshold':<24}{'factor':>7}{'value':>12}{'false alarms':>15}{'detected':>12}{'edge faults':>13}")
    for name in names:
        for factor in FACTORS:
            key = f"{name}@{factor:g}"
            alarms = sum(r["counts"][key]["alarm"] for r in results)
            caught = sum(r["counts"][key]["caught"] for r in results)
            caught_edges = sum(r["counts"][key]["edges"] for r in results)
            value = scaled(name, factor)
            print(
                f"{name:<24}{factor:>7g}{value:>12.4g}{f'{alarms}/{len(results)}':>15}{f'{caught}/{relevant}':>12}"
                f"{f'{caught_edges}/{edges}':>13}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
