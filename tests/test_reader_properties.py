"""Property tests of the reader and writer.

- Round trip: ``read(write(s)) == s`` on generated scenes.
- Robustness: the ``.rt`` files under ``csgcheck/scenes/`` mutated by the mutators of
  ``tools/fuzz_reader.py`` (driven here by Hypothesis, so that failures shrink) never raise
  anything but ``SceneError``, located on a line of the input, with a short one-line message;
  accepted ones survive the writer: 2500 examples of one to three mutators, 150 of each alone.
  ``tools/fuzz_reader.py --count 100000`` is the long run.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from csgcheck import scenes
from csgcheck.scenes import SceneError

from .strategies import scenes_

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tools"))
import fuzz_reader  # noqa: E402

TEXTS = fuzz_reader.seed_texts()
FUZZ = settings(deadline=None, suppress_health_check=[HealthCheck.too_slow])


class _Drawn:
    """``fuzz_reader.Chooser`` on Hypothesis's ``draw``: the mutators' choices become Hypothesis's."""

    def __init__(self, draw):
        self._draw = draw

    def integer(self, low: int, high: int) -> int:
        return self._draw(st.integers(low, high))

    def binary(self, max_size: int) -> bytes:
        return self._draw(st.binary(max_size=max_size))


@st.composite
def mutated(draw, names: tuple[str, ...] | None = None) -> bytes:
    """A scene file mutated by ``names`` (default: one to three mutators chosen by Hypothesis)."""
    return fuzz_reader.mutate(_Drawn(draw), TEXTS, names)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenes_())
def test_round_trip_on_generated_scenes(scene):
    text = scenes.write_text(scene)
    assert scenes.read_text(text) == scene


@settings(FUZZ, max_examples=2500)
@given(mutated())
def test_mutated_scenes_raise_only_located_scene_errors(data):
    fuzz_reader.check(data)


@pytest.mark.parametrize("name", fuzz_reader.MUTATORS)
def test_each_mutator_alone_gives_only_located_scene_errors(name):
    @settings(FUZZ, max_examples=150)
    @given(mutated((name,)))
    def run(data):
        fuzz_reader.check(data)

    run()


def test_the_mutators_make_what_they_promise():
    def made(name: str, seed: int) -> str:
        ch = fuzz_reader.RandomChooser(fuzz_reader.random.Random(seed))
        return fuzz_reader.mutate(ch, TEXTS, (name,)).decode("utf-8", "surrogateescape")

    texts = {name: [made(name, seed) for seed in range(30)] for name in fuzz_reader.MUTATORS}
    assert all(max(len(w) for w in t.split()) >= 4300 for t in texts["huge_number"])
    assert any(max(len(w) for w in t.split()) >= 2**20 for t in texts["huge_token"])
    breaks = set(fuzz_reader.LINE_BREAKS)
    assert all(breaks & set(t) for t in texts["line_break"])
    assert all(set(fuzz_reader.CONTROLS) & set(t) for t in texts["control"])
    assert all("\r\n" in t for t in texts["crlf"])
    changing = ("huge_number", "line_break", "control", "huge_token", "crlf")
    assert set(TEXTS).isdisjoint(t for name in changing for t in texts[name])


def test_check_catches_what_breaks_the_contract(monkeypatch):
    """The fuzzer's check fails on an escaping exception, a mislocated error and a long message."""
    good = TEXTS[0].encode()
    assert fuzz_reader.check(good) is None
    for raised, failure in [
        (ValueError("Exceeds the limit (4300 digits)"), fuzz_reader.EscapeError),
        (SceneError("bad", "fuzz.rt", good.count(b"\n") + 2, 1), fuzz_reader.BadResultError),
        (SceneError("x" * 301, "fuzz.rt", 1, 1), fuzz_reader.BadResultError),
        (SceneError("bad", "fuzz.rt", 1, 200), fuzz_reader.BadResultError),
    ]:

        def read_text(data, path="<string>", raised=raised):
            raise raised

        monkeypatch.setattr(scenes, "read_text", read_text)
        with pytest.raises(failure):
            fuzz_reader.check(good)


def test_the_fuzz_command_runs_and_summarises(capsys):
    assert fuzz_reader.main(["--count", "40", "--seed", "7"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "fuzzing the .RT reader: 40 inputs from 0, seed 7"
    assert out[-1].startswith("40 inputs, ") and out[-1].endswith(" scene errors, 0 escapes")
