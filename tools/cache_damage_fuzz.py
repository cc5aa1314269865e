"""The longer run of the kernel cache's damage test (issue 40; tests/test_cache_damage.py runs
a chosen few in ``make test``): ``--count`` cases drawn with ``--seed`` from every damage of
every file of the cache (``all_cases``: each file cut short, changed, emptied, deleted, replaced
by a FIFO, a folder or a link to /dev/zero, a folder by a file, alone and with the build record
lost or garbled besides). Each case copies a cache built once, damages it and renders
``goruntu2 --size 40x25`` twice: the first render must exit 0 without a traceback and draw the
pristine picture, the second must be a hit. A case costs two renders and, where it removes
PoCL's entry, a compile (about 5-15 s a case on 2 cores).

Usage::

    .venv/bin/python tools/cache_damage_fuzz.py --seed 1 --count 20
    .venv/bin/python tools/cache_damage_fuzz.py --all

Exit 1 where a case failed (each failure printed), else 0.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from tests.test_cache_damage import Mode, Pristine, all_cases, build_pristine, check_case, seeded_cases  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--count", type=int, default=20)
    parser.add_argument("--all", action="store_true", help="every case, in order")
    args = parser.parse_args(argv)
    cases = all_cases() if args.all else seeded_cases(args.seed, args.count)
    failed = 0
    with tempfile.TemporaryDirectory(prefix="csgcheck-cache-damage-") as tmp:
        root = Path(tmp)
        pristine: dict[Mode, Pristine] = {}
        for i, case in enumerate(cases):
            if case.mode not in pristine:
                folder = root / f"pristine-{case.mode.value}"
                folder.mkdir()
                pristine[case.mode] = build_pristine(folder, case.mode)
            work = root / f"case-{i}"
            work.mkdir()
            try:
                check_case(case, pristine[case.mode], work)
            except BaseException as exc:  # an assertion, or pytest.fail on a hang
                if isinstance(exc, KeyboardInterrupt):
                    raise
                failed += 1
                print(f"FAIL {case.name}: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}")
            else:
                print(f"ok   {case.name}", flush=True)
    print(f"{len(cases) - failed} of {len(cases)} cases passed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
