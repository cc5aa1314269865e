"""Property tests of the reader and writer.

- Round trip: ``read(write(s)) == s`` on generated scenes.
- Robustness: mutated, truncated and garbage versions of the thesis scenes never
  raise anything but ``SceneError`` (2000+ examples).
"""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import scenes
from scenes import SceneError

from .strategies import scenes_

THESIS_TEXTS = [(scenes.LIBRARY / f"{n}.rt").read_text() for n in ("goruntu1", "goruntu2", "goruntu3")]
FUZZ_ALPHABET = "0123456789.-+eE= \n\t#PCNAMEDLOCXRS*/\x00\u00b0\u00e9"


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenes_())
def test_round_trip_on_generated_scenes(scene):
    text = scenes.write_text(scene)
    assert scenes.read_text(text) == scene


@st.composite
def mutated(draw) -> bytes:
    text = draw(st.sampled_from(THESIS_TEXTS))
    how = draw(st.sampled_from(["truncate", "chars", "lines", "tokens", "garbage"]))
    if how == "truncate":
        return text[: draw(st.integers(0, len(text)))].encode()
    if how == "garbage":
        return draw(st.binary(max_size=400))
    if how == "lines":
        lines = text.splitlines()
        for _ in range(draw(st.integers(1, 4))):
            i, j = draw(st.integers(0, len(lines) - 1)), draw(st.integers(0, len(lines) - 1))
            op = draw(st.sampled_from(["delete", "duplicate", "swap"]))
            if op == "delete" and len(lines) > 1:
                del lines[i]
            elif op == "duplicate":
                lines.insert(j, lines[i])
            else:
                lines[i], lines[j] = lines[j], lines[i]
        return "\n".join(lines).encode()
    if how == "tokens":
        words = text.split(" ")
        for _ in range(draw(st.integers(1, 4))):
            i = draw(st.integers(0, len(words) - 1))
            words[i] = draw(st.sampled_from(["nan", "inf", "-1", "0", "1e400", "1e-400", "P1", "C", "=", "", "9" * 40]))
        return " ".join(words).encode()
    chars = list(text)
    for _ in range(draw(st.integers(1, 8))):
        i = draw(st.integers(0, len(chars)))
        op = draw(st.sampled_from(["insert", "delete", "replace"]))
        c = draw(st.sampled_from(FUZZ_ALPHABET))
        if op == "insert":
            chars.insert(i, c)
        elif chars and i < len(chars):
            if op == "delete":
                del chars[i]
            else:
                chars[i] = c
    return "".join(chars).encode("utf-8")


@settings(max_examples=2500, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated())
def test_mutated_scenes_raise_only_scene_errors(data):
    try:
        scene = scenes.read_text(data, "fuzz.rt")
    except SceneError as err:
        assert err.path == "fuzz.rt" and err.line >= 1 and err.column >= 1
        assert "\n" not in str(err)
    else:
        # Whatever is accepted must survive the writer too.
        assert scenes.read_text(scenes.write_text(scene)) == scene
