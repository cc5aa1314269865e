#!/usr/bin/env python3
"""Fuzz what a user types and writes besides scenes: command lines, environment settings,
renderer configurations and declarations, baselines. Nothing but the one-line errors may come
out (issue 23: nine tracebacks were found by hand on e86e542).

    .venv/bin/python tools/fuzz_inputs.py --count 100000 [--seed S] [--start I]

Input ``I`` of seed ``S`` is made from ``random.Random(f"{S}:{I}")`` alone (``--start I
--count 1`` remakes it) and is one of four kinds, in turn:

- **options**: a valid command line of a subcommand (:data:`COMMAND_LINES`) with a value
  replaced (:data:`NASTY_VALUES`, or one made by the reader fuzzer's text mutators), an
  option dropped, doubled or moved. ``build_parser().parse_args`` must give a namespace or
  exit 0/2 (argparse's one line); the argparse types are the options' checks.
- **settings**: ``$CSGCHECK_TOOL_TIMEOUT`` and ``$CSGCHECK_MAX_MEMORY`` set to such values;
  ``csgcheck.harness.cli.check_settings`` must pass or raise ``SettingError``.
- **configs**: ``tools/self-renderer.toml`` and a fuller one, mutated as text
  (``tools/fuzz_reader.py``'s mutators); ``csgcheck.harness.renderers.declared`` must give renderers
  or raise ``ContractError``; so must a ``--renderer`` or ``--model`` declaration.
- **baselines**: a real ``summary.json`` (the report of goruntu2 at 32x20 by the reference,
  made once at start) with a value at a random path replaced by another JSON value, or its
  text mutated. Read as ``report`` reads it, ``baseline.baseline_error`` must name what is
  wrong, or else ``baseline.regressions`` against the true summary must run.

Prints progress, then ``N inputs, K refused (by kind), E escapes``; exits 1 after printing the seed,
index and input of each escape. ``tests/test_robust_cli.py`` runs 2000 of them.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import random
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
for path in (ROOT, ROOT / "tools"):
    if str(path) not in sys.path:
        sys.path.insert(0, str(path))

import fuzz_reader  # noqa: E402

from csgcheck.harness.cli import build_parser, check_settings  # noqa: E402
from csgcheck.harness.renderers import ContractError, declared, parse_declaration, parse_model  # noqa: E402
from csgcheck.harness.report.baseline import baseline_error, regressions  # noqa: E402
from csgcheck.scenes import SettingError  # noqa: E402

#: Valid command lines, one or more per subcommand; values are replaced, options moved.
COMMAND_LINES = (
    [
        "render",
        "goruntu2",
        "-o",
        "x.png",
        "--size",
        "32x20",
        "--precision",
        "fp32",
        "--samples",
        "2",
        "--specular",
        "blinn",
        "--csg-tolerance",
        "1e-6",
        "--max-memory",
        "2G",
        "--program",
        "auto",
    ],
    [
        "compare",
        "goruntu1",
        "--size",
        "64x40",
        "--renderers",
        "ref,pov",
        "--out",
        "o",
        "--json",
        "--model",
        "mine:shadows=false",
        "--renderer",
        "mine=prog {scene} {out}",
        "--fail-undecided",
    ],
    [
        "report",
        "goruntu1",
        "goruntu2",
        "-o",
        "r",
        "--jobs",
        "2",
        "--baseline",
        "b.json",
        "--size",
        "64x40",
        "--max-memory",
        "512M",
    ],
    ["report", "goruntu2", "--scheduler", "tcp://127.0.0.1:8786", "--precision", "fp64"],
    [
        "fuzz",
        "--count",
        "5",
        "--seed",
        "3",
        "--size",
        "48x30",
        "--max-primitives",
        "6",
        "--workers",
        "2",
        "--reduce-budget",
        "40",
        "--stop-after",
        "2",
        "-o",
        "f",
    ],
    ["fuzz", "--minutes", "1", "--scheduler", "tls://10.0.0.5:8786", "--no-metamorphic"],
    ["tradeoff", "goruntu2", "--size", "64x40", "--repeats", "2", "--budget", "flip=0.02", "-o", "t"],
    ["stress", "goruntu2", "--size", "64x40", "--no-povray", "-o", "s"],
    [
        "convert",
        "goruntu2",
        "--to",
        "scad",
        "-o",
        "g.scad",
        "--size",
        "64x40",
        "--tolerance-px",
        "0.25",
        "--nudge",
        "0.001",
        "--render",
        "--json",
        "--strict",
    ],
    ["selftest", "goruntu1", "--faults", "no-shadows,sphere-larger", "--size", "64x40", "--json"],
    ["suggest", "mine", "goruntu1", "--size", "64x40", "--renderer", "mine=prog {scene}"],
    ["metamorphic", "goruntu2", "--size", "64x40", "--precision", "fp32"],
    ["validate", "csgcheck/scenes/goruntu1.rt", "csgcheck/scenes/goruntu2.rt"],
)
#: Values that broke or could break an option's check.
NASTY_VALUES = (
    "",
    " ",
    "-",
    "--",
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e400",
    "-1e400",
    "1e-400",
    "0",
    "-0",
    "-1",
    "-5",
    "9" * 400,
    "9" * 5000,
    "0x10",
    "1_000",
    "٣٣",
    "٣٣x٣٣",
    "３２x２０",
    "32x",
    "x20",
    "32x20x2",
    "0x0",
    "1.5G",
    "2GiB",
    "1e3M",
    "99999999999999999999T",
    "notanaddress",
    "tcp://[::1",
    "inproc://x",
    "tls://x",
    "tcp://h:99999",
    "tcp://:0",
    "ref,,pov",
    ",",
    "ref,nosuch",
    "\x00",
    "a\nb",
    "\u2028",
    "é" * 50,
    "{scene}",
    "mine:",
    ":x=1",
    "mine:shadows=maybe",
    "flip=",
    "flip=2",
    "ssim=nan",
    "=",
    "/dev/full",
    "/proc/x",
    "." * 300,
)
#: A configuration using every key, besides tools/self-renderer.toml.
FULL_CONFIG = """\
[renderers.mine]
command = ["python3", "render.py", "{scene}", "{width}", "{height}", "{out}"]
colour = "linear"
label = "my renderer"
timeout = 30

[renderers.mine.model]
shadows = false
specular = "none"
reflection = true

[renderers.other]
command = ["other", "{scene}", "{out}"]
"""
#: JSON values a baseline's value is replaced by.
JSON_VALUES = (None, True, 0, -1, 1e308, "x", "", [], {}, [[[[]]]], {"scene": 5}, [1, 2], {"agreement": "x"})


def _pick(rng: random.Random, items):
    return items[rng.randrange(len(items))]


def _value(rng: random.Random) -> str:
    if rng.random() < 0.7:
        return _pick(rng, NASTY_VALUES)
    base = _pick(rng, ("32x20", "2G", "tcp://127.0.0.1:8786", "ref,pov", "0.25", "mine:shadows=false", "flip=0.02"))
    chooser = fuzz_reader.RandomChooser(rng)
    name = _pick(rng, tuple(fuzz_reader.TEXT_MUTATORS))
    return fuzz_reader.TEXT_MUTATORS[name](base, chooser)[:6000]


def command_line(rng: random.Random) -> list[str]:
    """A mutated command line."""
    argv = list(_pick(rng, COMMAND_LINES))
    for _ in range(rng.randint(1, 3)):
        i = rng.randrange(1, len(argv))
        move = rng.random()
        if move < 0.6:
            argv[i] = _value(rng)
        elif move < 0.75:
            del argv[i]
        elif move < 0.9:
            argv.insert(i, argv[i])
        else:
            argv.insert(rng.randrange(1, len(argv)), argv.pop(i))
        if len(argv) < 2:
            argv.append(_value(rng))
    return argv


def check_command_line(argv: list[str]) -> bool:
    """Parse ``argv``; True when it was refused (exit 2). Raises what else escapes."""
    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
        try:
            build_parser().parse_args(argv)
        except SystemExit as exc:
            if exc.code not in (0, 2):
                raise AssertionError(f"parse_args exited {exc.code!r}") from None
            return exc.code == 2
    return False


def check_setting(rng: random.Random) -> bool:
    """Set one setting to a nasty value and check them; True when refused."""
    name = _pick(rng, ("CSGCHECK_TOOL_TIMEOUT", "CSGCHECK_MAX_MEMORY"))
    value = _value(rng).replace("\x00", "")  # the environment cannot hold NUL
    old = os.environ.get(name)
    os.environ[name] = value
    try:
        check_settings()
        return False
    except SettingError as exc:
        if "\n" in str(exc) or len(str(exc)) > 300:
            raise AssertionError(f"setting error of {len(str(exc))} characters or several lines") from None
        return True
    finally:
        if old is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = old


def check_config(rng: random.Random, folder: Path) -> bool:
    """A mutated configuration file or declaration; True when refused."""
    chooser = fuzz_reader.RandomChooser(rng)
    kind = rng.random()
    try:
        if kind < 0.2:
            parse_declaration(_value(rng) if rng.random() < 0.5 else f"mine={_value(rng)}")
        elif kind < 0.3:
            parse_model(f"mine:{_value(rng)}")
        else:
            texts = [(ROOT / "tools" / "self-renderer.toml").read_text(), FULL_CONFIG]
            data = fuzz_reader.mutate(chooser, texts)
            path = folder / "csgcheck.toml"
            path.write_bytes(data)
            declared(path)
    except ContractError as exc:
        if "\n" in str(exc).strip() or len(str(exc)) > 600:
            raise AssertionError(
                f"contract error of {len(str(exc))} characters or several lines: {str(exc)[:200]!r}"
            ) from None
        return True
    return False


def _replace_somewhere(rng: random.Random, data: object) -> object:
    """``data`` with one value, at a random path, replaced by a JSON value."""
    if not isinstance(data, (dict, list)) or not data or rng.random() < 0.15:
        return _pick(rng, JSON_VALUES)
    keys = list(data) if isinstance(data, dict) else list(range(len(data)))
    key = _pick(rng, keys)
    out = dict(data) if isinstance(data, dict) else list(data)
    out[key] = _replace_somewhere(rng, data[key])
    return out


def check_baseline(rng: random.Random, summary: dict, text: str) -> bool:
    """A mutated baseline read and compared as ``report`` does; True when refused."""
    if rng.random() < 0.7:
        raw = json.dumps(_replace_somewhere(rng, summary))
    else:
        raw = fuzz_reader.mutate(fuzz_reader.RandomChooser(rng), [text]).decode("utf-8", "replace")
    try:
        baseline = json.loads(raw)
    except (ValueError, RecursionError):  # as report reads it (csgcheck/harness/commands/report_cmd.py)
        return True
    wrong = baseline_error(baseline)
    if wrong is not None:
        return True
    regressions(summary, baseline)
    return False


def real_summary(folder: Path) -> dict:
    """The summary.json of ``report goruntu2`` at 32x20 by the reference alone."""
    out = folder / "report"
    cmd = [
        sys.executable,
        "-m",
        "csgcheck",
        "report",
        "goruntu2",
        "--size",
        "32x20",
        "--renderers",
        "ref",
        "-o",
        str(out),
    ]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    if proc.returncode != 4:  # the reference alone is "not checked" (exit 4), with its summary written
        raise RuntimeError(f"the report for the baselines exited {proc.returncode}: {proc.stderr[-500:]}")
    return json.loads((out / "summary.json").read_text())


def one(seed: int, index: int, summary: dict, folder: Path) -> tuple[str, Callable[[], bool], str]:
    """Input ``index`` of ``seed``: its kind, its check and how to show it."""
    rng = random.Random(f"{seed}:{index}")
    kind = ("options", "settings", "configs", "baselines")[index % 4]
    if kind == "options":
        argv = command_line(rng)
        return kind, lambda: check_command_line(argv), repr(argv)[:600]
    if kind == "settings":
        return kind, lambda: check_setting(rng), "(a setting)"
    if kind == "configs":
        return kind, lambda: check_config(rng, folder), "(a configuration)"
    text = json.dumps(summary)
    return kind, lambda: check_baseline(rng, summary, text), "(a baseline)"


def run(count: int, seed: int, start: int = 0, summary: dict | None = None, quiet: bool = False) -> tuple[int, dict]:
    """Fuzz ``count`` inputs from ``start``; the number of escapes and, per kind, how many
    inputs were refused."""
    with tempfile.TemporaryDirectory(prefix="csgcheck-fuzz-inputs-") as tmp:
        folder = Path(tmp)
        summary = summary if summary is not None else real_summary(folder)
        escapes, refused = 0, dict.fromkeys(("options", "settings", "configs", "baselines"), 0)
        began = time.perf_counter()
        for done, index in enumerate(range(start, start + count), 1):
            kind, check, shown = one(seed, index, summary, folder)
            try:
                refused[kind] += check()
            except Exception as exc:  # anything but the one-line errors is a finding
                escapes += 1
                print(f"ESCAPE input {index} of seed {seed} ({kind}): {type(exc).__name__}: {str(exc)[:300]}")
                print(f"  input: {shown}")
                print(f"  remake it: tools/fuzz_inputs.py --seed {seed} --start {index} --count 1")
            if not quiet and done % max(1, count // 10) == 0:
                print(f"{done}/{count} inputs, {time.perf_counter() - began:.0f} s", flush=True)
        if not quiet:
            print(f"{count} inputs, {sum(refused.values())} refused ({refused}), {escapes} escapes")
        return escapes, refused


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--count", type=int, default=10000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--start", type=int, default=0)
    args = p.parse_args(argv)
    return 1 if run(args.count, args.seed, args.start)[0] else 0


if __name__ == "__main__":
    sys.exit(main())
