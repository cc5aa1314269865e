#!/usr/bin/env python3
"""Fuzz the ``.RT`` reader: a mutated scene must give a scene or a located ``SceneError``, nothing else.

    .venv/bin/python tools/fuzz_reader.py --count 100000 [--seed S] [--start I]

Each input is one of the ``.rt`` files under ``csgcheck/scenes/`` (the bundled scenes and the built
extreme cases) changed by one to three mutators (:data:`MUTATORS`): truncation, character,
line and token edits, numbers of thousands of digits, Unicode and ASCII line breaks
(U+2028, U+2029, U+0085, ``\\v``, ``\\f``, ``\\x1c``-``\\x1e``, a bare ``\\r``), control characters,
1 MiB tokens, CR LF line ends, stray bytes and random bytes. :func:`check` reads it and
insists on the reader's contract: only :class:`~csgcheck.scenes.errors.SceneError` comes out, on a line
of the input, within it, in a message of at most :data:`MAX_MESSAGE` characters; the text
and its bytes read alike; an accepted scene survives the writer.

Input ``I`` of seed ``S`` is made from ``random.Random(f"{S}:{I}")`` alone, so
``--seed S --start I --count 1`` remakes it. Prints progress, then ``N inputs, K scene errors,
E escapes``; exits 1 (after printing the seed, index and input of each) when anything but a
``SceneError`` escaped or an error broke the contract.

The mutators take a :class:`Chooser`, so the Hypothesis test of the same contract
(``tests/test_reader_properties.py``) drives the very same code with Hypothesis's choices.
"""

from __future__ import annotations

import argparse
import random
import re
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Protocol

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from csgcheck import scenes  # noqa: E402
from csgcheck.scenes import SceneError  # noqa: E402

#: Longest error message the reader may give (its values are cut; see ``rt_reader.quote``).
MAX_MESSAGE = 300
#: Characters the ``chars`` mutator inserts or writes over others.
ALPHABET = "0123456789.-+eE= \n\t#PCNAMEDLOCXRS*/\x00\u00b0\u00e9"
#: Words the ``tokens`` mutator writes over others.
SPECIAL_TOKENS = ("nan", "inf", "-1", "0", "1e400", "1e-400", "P1", "C", "=", "", "9" * 40, "END", "CSG", "#")
#: Line breaks of ``str.splitlines`` that are not ``\\n``, and the lone carriage return.
LINE_BREAKS = ("\u2028", "\u2029", "\u0085", "\v", "\f", "\x1c", "\x1d", "\x1e", "\r")
#: Control characters (C0, DEL and C1) other than tab and line feed.
CONTROLS = tuple(chr(c) for c in (*range(0x00, 0x09), *range(0x0B, 0x20), *range(0x7F, 0xA0)))
#: Lengths of the huge tokens: 1 KiB to 1 MiB.
HUGE_LENGTHS = (1 << 10, 1 << 16, 1 << 20)
_NUMBER_TOKEN = re.compile(r"(?<![\w.+-])[+-]?\d+(?:\.\d*)?(?:[eE][+-]?\d+)?(?![\w.])")
_WORD = re.compile(r"[^\s=#]+")


class Chooser(Protocol):
    """Where the mutators' choices come from: ``random.Random`` here, Hypothesis in the tests."""

    def integer(self, low: int, high: int) -> int:
        """An integer in [low, high]."""
        ...

    def binary(self, max_size: int) -> bytes:
        """At most ``max_size`` bytes."""
        ...


class RandomChooser:
    """A :class:`Chooser` on ``random.Random``."""

    def __init__(self, rng: random.Random):
        self.rng = rng

    def integer(self, low: int, high: int) -> int:
        return self.rng.randint(low, high)

    def binary(self, max_size: int) -> bytes:
        return self.rng.randbytes(self.rng.randint(0, max_size))


def pick(ch: Chooser, items: Sequence):
    """One of ``items``."""
    return items[ch.integer(0, len(items) - 1)]


# ------------------------------------------------------------------ text mutators: str -> str
def truncate(text: str, ch: Chooser) -> str:
    """The text cut anywhere."""
    return text[: ch.integer(0, len(text))]


def chars(text: str, ch: Chooser) -> str:
    """One to eight characters inserted, deleted or replaced."""
    for _ in range(ch.integer(1, 8)):
        i = ch.integer(0, len(text))
        op, c = pick(ch, ("insert", "delete", "replace")), pick(ch, ALPHABET)
        if op == "insert":
            text = text[:i] + c + text[i:]
        elif i < len(text):
            text = text[:i] + ("" if op == "delete" else c) + text[i + 1 :]
    return text


def lines(text: str, ch: Chooser) -> str:
    """One to four lines deleted, duplicated or swapped."""
    rows = text.split("\n")
    for _ in range(ch.integer(1, 4)):
        i, j = ch.integer(0, len(rows) - 1), ch.integer(0, len(rows) - 1)
        op = pick(ch, ("delete", "duplicate", "swap"))
        if op == "delete" and len(rows) > 1:
            del rows[i]
        elif op == "duplicate":
            rows.insert(j, rows[i])
        else:
            rows[i], rows[j] = rows[j], rows[i]
    return "\n".join(rows)


def tokens(text: str, ch: Chooser) -> str:
    """One to four space-separated words replaced by NaN, infinities, names, ``=`` and the like."""
    words = text.split(" ")
    for _ in range(ch.integer(1, 4)):
        words[ch.integer(0, len(words) - 1)] = pick(ch, SPECIAL_TOKENS)
    return " ".join(words)


def huge_number(text: str, ch: Chooser) -> str:
    """A number replaced by one of 4300 to 10000 digits (past ``int``'s limit), in one of several forms."""
    digits = "".join(pick(ch, "0123456789") for _ in range(4)) * (ch.integer(4300, 10000) // 4)
    form = pick(ch, ("int", "negative", "zeros", "decimal", "fraction", "exponent", "junk"))
    number = {
        "int": "9" + digits,
        "negative": "-9" + digits,
        "zeros": "0" * len(digits) + "1",
        "decimal": digits[: len(digits) // 2] + "." + digits[len(digits) // 2 :],
        "fraction": "0." + "0" * len(digits) + "1",
        "exponent": "1e" + digits,
        "junk": "9" + digits + "x",
    }[form]
    return _replace_one(text, _NUMBER_TOKEN, number, ch)


def line_break(text: str, ch: Chooser) -> str:
    """A Unicode or ASCII line break other than ``\\n`` inserted, or put in place of a ``\\n``."""
    brk = pick(ch, LINE_BREAKS)
    if ch.integer(0, 1) and "\n" in text:
        return _replace_one(text, re.compile("\n"), brk, ch)
    i = ch.integer(0, len(text))
    return text[:i] + brk + text[i:]


def control(text: str, ch: Chooser) -> str:
    """One to three control characters inserted."""
    for _ in range(ch.integer(1, 3)):
        i = ch.integer(0, len(text))
        text = text[:i] + pick(ch, CONTROLS) + text[i:]
    return text


def huge_token(text: str, ch: Chooser) -> str:
    """A word replaced by (or a line added of) a token of up to 1 MiB: letters, digits, a name or a number."""
    n = pick(ch, HUGE_LENGTHS)
    token = pick(ch, ("A" * n, "9" * n, "9" * n + "x", "1." + "5" * n, ("P1" * n)[:n], "-" * n, "=" * n))
    if ch.integer(0, 3) == 0:
        at = ch.integer(0, text.count("\n"))
        rows = text.split("\n")
        return "\n".join([*rows[:at], token, *rows[at:]])
    return _replace_one(text, _WORD, token, ch)


def crlf(text: str, ch: Chooser) -> str:
    """CR LF line ends, everywhere or on one line."""
    if ch.integer(0, 1):
        return text.replace("\n", "\r\n")
    return _replace_one(text, re.compile("\n"), "\r\n", ch)


def _replace_one(text: str, pattern: re.Pattern, new: str, ch: Chooser) -> str:
    """``text`` with one match of ``pattern`` (chosen by ``ch``) replaced by ``new``; unchanged if none."""
    spans = [m.span() for m in pattern.finditer(text)]
    if not spans:
        return text
    a, b = pick(ch, spans)
    return text[:a] + new + text[b:]


# ---------------------------------------------------------------- byte mutators: bytes -> bytes
def stray_bytes(data: bytes, ch: Chooser) -> bytes:
    """A few random bytes (mostly not UTF-8) put in anywhere."""
    i = ch.integer(0, len(data))
    return data[:i] + ch.binary(4) + data[i:]


def garbage(data: bytes, ch: Chooser) -> bytes:
    """Random bytes instead of the file."""
    return ch.binary(400)


TEXT_MUTATORS: dict[str, Callable[[str, Chooser], str]] = {
    f.__name__: f for f in (truncate, chars, lines, tokens, huge_number, line_break, control, huge_token, crlf)
}
BYTE_MUTATORS: dict[str, Callable[[bytes, Chooser], bytes]] = {f.__name__: f for f in (stray_bytes, garbage)}
#: Every mutator's name.
MUTATORS = (*TEXT_MUTATORS, *BYTE_MUTATORS)


def seed_texts() -> list[str]:
    """The texts mutated: every ``.rt`` file under ``csgcheck/scenes/`` (the bundled scenes first)."""
    paths = [scenes.LIBRARY / f"{name}.rt" for name in scenes.bundled()]
    paths += sorted((scenes.LIBRARY / "extreme").glob("*.rt"))
    return [p.read_text(encoding="ascii") for p in paths]


def mutate(ch: Chooser, texts: Sequence[str], names: Sequence[str] | None = None) -> bytes:
    """One of ``texts`` changed by the mutators ``names`` (by default one to three chosen by ``ch``).

    Text mutators run first, in order, then the text is UTF-8 encoded and the byte mutators run.
    """
    if names is None:
        names = [pick(ch, MUTATORS) for _ in range(ch.integer(1, 3))]
    text = pick(ch, texts)
    for name in names:
        if name in TEXT_MUTATORS:
            text = TEXT_MUTATORS[name](text, ch)
    data = text.encode("utf-8")
    for name in names:
        if name in BYTE_MUTATORS:
            data = BYTE_MUTATORS[name](data, ch)
    return data


# ------------------------------------------------------------------------------- the contract
class EscapeError(AssertionError):
    """Something other than a ``SceneError`` came out of the reader (or the writer)."""


class BadResultError(AssertionError):
    """A ``SceneError`` that breaks the contract (position, message), or a scene that does not round-trip."""


def _cut(text: str, limit: int = 300) -> str:
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"


def check(data: bytes, path: str = "fuzz.rt") -> SceneError | None:
    """Read ``data``; its ``SceneError``, or None for a valid scene (which must survive the writer).

    Raises
    ------
    EscapeError
        When anything but a ``SceneError`` escapes (chained to it).
    BadResultError
        When the error is not located inside the input, its message is too long or spans
        lines, the text (when UTF-8) reads differently from its bytes, or the scene does
        not round-trip.
    """
    err = _read(data, path)
    if err is not None:
        _check_error(err, data, path)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        return err
    again = _read(text, path)
    if _outcome(again) != _outcome(err):
        raise BadResultError(f"bytes give {_outcome(err)!r}, the same text as str gives {_outcome(again)!r}")
    return err


def _read(data: bytes | str, path: str) -> SceneError | None:
    try:
        scene = scenes.read_text(data, path)
    except SceneError as err:
        return err
    except Exception as exc:
        raise EscapeError(f"{type(exc).__name__} escaped read_text: {_cut(str(exc))}") from exc
    try:
        again = scenes.read_text(scenes.write_text(scene))
    except Exception as exc:
        raise EscapeError(f"{type(exc).__name__} from reading the written scene: {_cut(str(exc))}") from exc
    if again != scene:
        raise BadResultError("an accepted scene does not survive write_text and read_text")
    return None


def _outcome(err: SceneError | None) -> tuple | None:
    return None if err is None else (err.line, err.column, err.message)


def _check_error(err: SceneError, data: bytes, path: str) -> None:
    rows = data.split(b"\n")
    if err.path != path:
        raise BadResultError(f"error names {err.path!r}, expected {path!r}")
    if not 1 <= err.line <= len(rows):
        raise BadResultError(f"error at line {err.line}, the input has {len(rows)} lines: {_cut(str(err))}")
    # Everything before the offending character is ASCII, so columns count bytes too.
    if not 1 <= err.column <= len(rows[err.line - 1]) + 1:
        raise BadResultError(f"error at column {err.column}, line {err.line} is shorter: {_cut(str(err))}")
    if len(err.message) > MAX_MESSAGE or "\n" in str(err) or "\r" in str(err):
        raise BadResultError(f"message of {len(err.message)} characters or on several lines: {_cut(err.message)}")
    if str(err) != f"{path}:{err.line}:{err.column}: {err.message}":
        raise BadResultError(f"str(error) is not path:line:column: message: {_cut(str(err))}")


# ------------------------------------------------------------------------------ the command
def _report_failure(seed: int, index: int, data: bytes, exc: AssertionError) -> None:
    saved = Path(tempfile.gettempdir()) / f"fuzz_reader-{seed}-{index}.rt"
    saved.write_bytes(data)
    print(f"FAILED input {index} of seed {seed}: {exc}", flush=True)
    if exc.__cause__ is not None:
        print(f"  caused by {type(exc.__cause__).__name__}", flush=True)
    print(f"  input ({len(data)} bytes, saved as {saved}): {_cut(repr(data), 600)}", flush=True)
    print(f"  remake it: tools/fuzz_reader.py --seed {seed} --start {index} --count 1", flush=True)


def run(count: int, seed: int, start: int = 0, progress: int = 0) -> int:
    """Fuzz ``count`` inputs from ``start``; print progress and the summary; the number of failures."""
    texts = seed_texts()
    errors = escapes = bad = 0
    slowest = (0.0, start)
    began = time.perf_counter()
    every = progress or max(1, count // 10)
    for done, index in enumerate(range(start, start + count), 1):
        data = mutate(RandomChooser(random.Random(f"{seed}:{index}")), texts)
        t0 = time.perf_counter()
        try:
            errors += check(data) is not None
        except EscapeError as exc:
            escapes += 1
            _report_failure(seed, index, data, exc)
        except BadResultError as exc:
            bad += 1
            _report_failure(seed, index, data, exc)
        slowest = max(slowest, (time.perf_counter() - t0, index))
        if done % every == 0 and done < count:
            elapsed = time.perf_counter() - began
            print(f"  {done}/{count} inputs, {errors} scene errors, {escapes} escapes ({elapsed:.0f} s)", flush=True)
    elapsed = time.perf_counter() - began
    accepted = count - errors - escapes - bad
    print(f"seed {seed}, {elapsed:.1f} s; {accepted} accepted; slowest input {slowest[1]} ({slowest[0]:.3f} s)")
    print(f"{count} inputs, {errors} scene errors, {escapes} escapes" + (f", {bad} bad results" if bad else ""))
    return escapes + bad


def main(argv: Sequence[str] | None = None) -> int:
    """The command line; 0 when the reader kept its contract on every input, 1 otherwise."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--count", type=int, default=100_000, help="how many inputs (default 100000)")
    parser.add_argument("--seed", type=int, default=None, help="the run's seed (default: a random one, printed)")
    parser.add_argument("--start", type=int, default=0, help="index of the first input (to remake one)")
    parser.add_argument("--progress", type=int, default=0, help="print progress every N inputs (default count/10)")
    args = parser.parse_args(argv)
    seed = random.SystemRandom().randrange(1 << 32) if args.seed is None else args.seed
    print(f"fuzzing the .RT reader: {args.count} inputs from {args.start}, seed {seed}", flush=True)
    return 1 if run(args.count, seed, args.start, args.progress) else 0


if __name__ == "__main__":
    sys.exit(main())
