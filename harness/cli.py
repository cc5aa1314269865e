"""The ``csgcheck`` command line: ``main(argv)`` dispatches to one module per subcommand.

Exit codes: 0 success, 1 a check found a disagreement (later commands), 2 a
usage or scene error. A user's mistake is one line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from scenes import SceneError

from .commands import COMMANDS
from .errors import UsageError


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every registered subcommand."""
    parser = argparse.ArgumentParser(
        prog="csgcheck",
        description="Cross-check CSG ray casting: the thesis reference renderer, POV-Ray and OpenSCAD.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module in COMMANDS:
        module.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``csgcheck`` with ``argv`` (default ``sys.argv[1:]``) and return the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
        return int(exc.code or 0)
    try:
        return int(args.run(args) or 0)
    except SceneError as exc:
        print(f"{exc.path}:{exc.line}:{exc.column}: error: {exc.message}", file=sys.stderr)
        return 2
    except UsageError as exc:
        print(f"csgcheck: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("csgcheck: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
