"""Issue 40: csgcheck writes under its output folder (``report -o``, ``compare --out``) through no
link it did not make (csgcheck/harness/report/output_dir.py). A link planted at a scene's folder
or a picture's name sent the scene's page, ``summary.json`` and pictures outside ``-o``; now the
run is refused in one line naming the link, exit 2, before anything is rendered, and a link
planted during the run is refused at the write."""

from __future__ import annotations

import json
import os
import pickle

import numpy as np
import pytest

from csgcheck.harness.cli import main
from csgcheck.harness.report.output_dir import OutputFolder, OutputLinkError

#: The reference alone at a small size: exit 4 ("not checked") by design when nothing is refused.
RUN = ["--renderers", "ref", "--size", "40x25"]


@pytest.fixture
def elsewhere(tmp_path):
    """A folder outside the output folder, which must stay empty."""
    folder = tmp_path / "elsewhere"
    folder.mkdir()
    return folder


def _refused(capsys, code: int, link) -> str:
    err = capsys.readouterr().err
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert f"{link} is a symbolic link inside the output folder" in err, err
    return err


def test_a_link_at_a_scene_folder_in_report_o_is_refused(tmp_path, elsewhere, capsys):
    out = tmp_path / "reports"
    out.mkdir()
    (out / "goruntu2").symlink_to(elsewhere, target_is_directory=True)
    code = main(["report", "goruntu2", "-o", str(out), *RUN])
    _refused(capsys, code, out / "goruntu2")
    assert list(elsewhere.iterdir()) == []
    assert sorted(p.name for p in out.iterdir()) == ["goruntu2"]  # no index written either


def test_a_link_at_a_picture_in_a_scene_folder_is_refused(tmp_path, elsewhere, capsys):
    out = tmp_path / "reports"
    (out / "goruntu2").mkdir(parents=True)
    target = elsewhere / "ids.png"
    (out / "goruntu2" / "ref_ids.png").symlink_to(target)
    code = main(["report", "goruntu2", "-o", str(out), *RUN])
    _refused(capsys, code, out / "goruntu2" / "ref_ids.png")
    assert list(elsewhere.iterdir()) == [] and not target.exists()
    assert sorted(p.name for p in (out / "goruntu2").iterdir()) == ["ref_ids.png"]


def test_a_link_in_compare_out_is_refused(tmp_path, elsewhere, capsys):
    out = tmp_path / "page"
    out.mkdir()
    (out / "summary.json").symlink_to(elsewhere / "summary.json")
    code = main(["compare", "goruntu2", "--out", str(out), *RUN])
    _refused(capsys, code, out / "summary.json")
    assert list(elsewhere.iterdir()) == []


def test_the_output_folder_itself_may_be_the_users_link(tmp_path, capsys):
    """``-o`` and the folders above it are the user's: a link there is followed as named."""
    real = tmp_path / "real"
    real.mkdir()
    (tmp_path / "reports").symlink_to(real, target_is_directory=True)
    code = main(["report", "goruntu2", "-o", str(tmp_path / "reports"), *RUN])
    assert code == 4, capsys.readouterr()  # the reference alone: not checked, by design
    assert (real / "goruntu2" / "index.html").is_file() and (real / "index.html").is_file()
    summary = json.loads((real / "goruntu2" / "summary.json").read_text())
    assert summary["folder"] == "goruntu2"


def test_a_link_planted_after_the_check_is_refused_at_the_write(tmp_path, elsewhere):
    """What changes during the run: the walk at each write opens every folder with
    O_NOFOLLOW, so a folder swapped for a link between the check and the write sends nothing
    out."""
    root = OutputFolder.of(tmp_path / "reports")
    scene = root / "goruntu2"
    scene.check()  # nothing there yet: passes, creates nothing
    assert not (tmp_path / "reports").exists()
    scene.make().write("index.html", "first")
    (tmp_path / "reports" / "goruntu2" / "index.html").unlink()
    (tmp_path / "reports" / "goruntu2").rmdir()
    (tmp_path / "reports" / "goruntu2").symlink_to(elsewhere, target_is_directory=True)
    for write in (
        lambda: scene.write("index.html", "second"),
        lambda: scene.write_png("ref.png", np.zeros((2, 2, 3), np.uint8)),
        scene.make,
    ):
        with pytest.raises(OutputLinkError, match="goruntu2 is a symbolic link"):
            write()
    assert list(elsewhere.iterdir()) == []


def test_a_link_at_a_file_name_is_refused_not_replaced(tmp_path, elsewhere):
    scene = OutputFolder.of(tmp_path) / "s"
    scene.make()
    (tmp_path / "s" / "ref.png").symlink_to(elsewhere / "ref.png")
    with pytest.raises(OutputLinkError, match="ref.png is a symbolic link"):
        scene.write_png("ref.png", np.zeros((2, 2), np.uint8))
    assert (tmp_path / "s" / "ref.png").is_symlink() and list(elsewhere.iterdir()) == []
    assert [p.name for p in (tmp_path / "s").iterdir()] == ["ref.png"]  # no temporary file left


def test_a_file_where_a_folder_goes_is_refused(tmp_path):
    (tmp_path / "goruntu2").write_text("mine")
    with pytest.raises(OutputLinkError, match="goruntu2 is not a folder"):
        (OutputFolder.of(tmp_path) / "goruntu2").make()
    assert (tmp_path / "goruntu2").read_text() == "mine"


def test_writes_are_atomic_and_the_folder_travels_to_a_worker(tmp_path):
    scene = pickle.loads(pickle.dumps(OutputFolder.of(tmp_path) / "a" / "b"))
    scene.make().write("summary.json", "{}")
    scene.write("summary.json", '{"k": 1}')
    assert os.listdir(tmp_path / "a" / "b") == ["summary.json"]  # replaced, no temporary file left
    assert json.loads((tmp_path / "a" / "b" / "summary.json").read_text()) == {"k": 1}
    error = pickle.loads(pickle.dumps(OutputLinkError("x is a symbolic link")))  # a Dask task's error
    assert isinstance(error, OutputLinkError) and str(error) == "x is a symbolic link"
    with pytest.raises(ValueError):
        OutputFolder.of(tmp_path) / ".."


@pytest.mark.parametrize(
    ("command", "planted"),
    [
        (["tradeoff", "goruntu2"], "tradeoff-goruntu2"),
        (["stress", "goruntu2", "--no-povray"], "stress-goruntu2"),
        (["fuzz", "--count", "1"], "scenes.jsonl"),
        (["fuzz", "--count", "1"], "findings.json"),
    ],
)
def test_the_studies_and_fuzz_refuse_a_link_in_o_before_any_work(tmp_path, elsewhere, capsys, command, planted):
    out = tmp_path / "out"
    out.mkdir()
    folder = not planted.endswith("json") and not planted.endswith("jsonl")
    (out / planted).symlink_to(elsewhere if folder else elsewhere / planted, target_is_directory=folder)
    code = main([*command, "-o", str(out)])
    _refused(capsys, code, out / planted)
    assert list(elsewhere.iterdir()) == []
    assert [p.name for p in out.iterdir()] == [planted]


def test_the_fuzz_log_is_made_anew_not_written_through_a_hard_link(tmp_path):
    """``open(path, "w")`` truncated a file hard-linked at ``scenes.jsonl``; the log is now a new
    file renamed onto the name."""
    other = tmp_path / "other.txt"
    other.write_text("keep me")
    (tmp_path / "out").mkdir()
    os.link(other, tmp_path / "out" / "scenes.jsonl")
    with (OutputFolder.of(tmp_path / "out")).open_new("scenes.jsonl") as log:
        log.write("{}\n")
    assert other.read_text() == "keep me"
    assert (tmp_path / "out" / "scenes.jsonl").read_text() == "{}\n"


def test_the_users_other_links_in_compare_out_are_left_alone(tmp_path, elsewhere, capsys):
    """``--out .`` in a project: only a link at a name csgcheck writes is refused."""
    out = tmp_path / "page"
    out.mkdir()
    (out / "notes.json").symlink_to(elsewhere / "notes.json")
    code = main(["compare", "goruntu2", "--out", str(out), *RUN])
    assert code == 4, capsys.readouterr()  # the reference alone: not checked, by design
    assert (out / "index.html").is_file() and (out / "notes.json").is_symlink()
    assert list(elsewhere.iterdir()) == []
