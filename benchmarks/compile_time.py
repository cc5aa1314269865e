"""Build time of the kernel against primitive count, generated against interpreted tracer
(issue 9: compile time grows at most linearly with the primitives).

For 10 ... 5000 spheres, as a flat union (standalone primitives, traced through a BVH) and
as a deep tree (a slab minus a chain of spheres), each build starts from empty caches
(ours and PoCL's, in temporary folders): ``build`` is the OpenCL build plus the first
launch (PoCL compiles the work-group function then), ``render`` the render that follows
at 160x100. ``generated`` is the scene's packet tracer (csgcheck/reference_renderer/packet.py),
which the renderer uses up to ``program.GENERATED_MAX_INSTRUCTIONS`` instructions (and
``packet.PACKET_MAX_SPANS`` leaves a top-level solid); ``interpreted`` the GENERIC_TRACE
program used beyond ("interp." marks a generated column that the packet limit sent to the
interpreter). Generated builds above ``--generated-max`` primitives are skipped
(minutes each). One process per measurement: PoCL's caches are per process.

Usage: ``.venv/bin/python benchmarks/compile_time.py [--counts 10,100,1000,5000]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

_CHILD = """
import json, sys
sys.path.insert(0, {root!r})
from benchmarks.bench import _many
from csgcheck.reference_renderer import program, render
from csgcheck.scenes.request import RenderRequest
program.GENERATED_MAX_INSTRUCTIONS = {threshold}
s = _many({n}, {deep})
r = render(s, RenderRequest(size=(160, 100), precision={precision!r}, aovs=False))
print(json.dumps({{"build": r.build_seconds, "render": r.seconds, "generic": "GENERIC_TRACE" in r.defines,
                  "global": "SPANS_GLOBAL" in r.defines, "instructions": int(program.pack(s).program_length)}}))
"""


def measure(n: int, deep: bool, generated: bool, precision: str) -> dict:
    """One fresh build and render in a child process with empty caches."""
    with tempfile.TemporaryDirectory(prefix="csgcheck-bench-") as tmp:
        env = dict(os.environ, CSGCHECK_CACHE=tmp, POCL_CACHE_DIR=tmp)  # both empty; PoCL keeps the build
        threshold = 10**9 if generated else -1
        code = _CHILD.format(root=str(ROOT), threshold=threshold, n=n, deep=deep, precision=precision)
        proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=3600)
        if proc.returncode != 0:
            return {"error": f"exit {proc.returncode}: {proc.stderr.strip().splitlines()[-1:]}"}
        return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--counts", default="10,100,1000,5000")
    ap.add_argument("--generated-max", type=int, default=1000, help="largest count built as generated code")
    ap.add_argument("--precision", choices=("fp32", "fp64"), default="fp32")
    args = ap.parse_args(argv)
    counts = [int(c) for c in args.counts.split(",")]
    print(f"kernel build time against primitive count ({args.precision}, 160x100, empty caches; seconds)")
    head = f"{'primitives':>10} {'tree':<5} {'generated build':>16} {'render':>8}"
    print(head + f" {'interpreted build':>18} {'render':>8}")
    for n in counts:
        for deep in (False, True):
            gen = measure(n, deep, True, args.precision) if n <= args.generated_max else None
            itp = measure(n, deep, False, args.precision)
            cells = []
            for m in (gen, itp):
                if m is None:
                    cells += ["skipped", "-"]
                elif "error" in m:
                    cells += [m["error"][:16], "-"]
                elif m is gen and m["generic"]:  # a solid of more leaves than a packet list holds
                    cells += [f"{m['build']:.2f} interp.", f"{m['render']:.3f}"]
                else:
                    cells += [f"{m['build']:.2f}", f"{m['render']:.3f}"]
            print(f"{n:>10} {'deep' if deep else 'flat':<5} {cells[0]:>16} {cells[1]:>8} {cells[2]:>18} {cells[3]:>8}")
            sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
