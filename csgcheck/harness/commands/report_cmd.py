"""``csgcheck report [SCENES...]``: compare every scene every way and write the HTML report,
its JSON summary and the comparison with a baseline."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from csgcheck import scenes
from csgcheck.harness.commands.common import (
    SSIM_MIN_SIDE,
    add_fail_undecided,
    add_max_memory,
    add_precision,
    add_renderer_options,
    check_output_file,
    check_output_folder,
    chosen_renderers,
    int_range,
    load_scene,
    require_ssim_size,
    scheduler_arg,
    shown,
    ssim_size_arg,
)
from csgcheck.harness.engine.runs import scene_report
from csgcheck.harness.errors import UsageError
from csgcheck.harness.report import baseline_pictures
from csgcheck.harness.report.baseline import baseline_error, dumps, updated
from csgcheck.harness.report.ci import CiOptions, console_lines, emit
from csgcheck.harness.report.log_text import log_line
from csgcheck.harness.report.output_dir import INDEX_FILES, OutputFolder
from csgcheck.harness.report.pages import EXIT_OK, EXIT_USAGE, now, unique_slugs, write_atomic, write_index
from csgcheck.harness.report.progress import Progress
from csgcheck.scenes.request import RenderRequest


def _tools(renderers) -> str:
    return ", ".join(r.version() for r in renderers[1:])


def _device() -> str:
    from csgcheck.reference_renderer import build

    try:
        return build.get_device().description
    except build.OpenCLUnavailableError as exc:
        raise UsageError(str(exc)) from None


def run(args: argparse.Namespace) -> int:
    specs = args.scenes or scenes.report_scenes()
    loaded = [load_scene(spec) for spec in specs]  # every scene must read before anything is written
    if args.size is None:
        for scene in loaded:
            require_ssim_size((scene.resolution.xres, scene.resolution.yres), f"scene {scene.name}")
    out = check_output_folder(args.output, "-o")
    if out.is_symlink() and not out.exists():  # made when missing, through no dangling link
        raise UsageError(f"-o {shown(str(out))}: is a dangling link, expected a folder")
    renderers = chosen_renderers(args)
    baseline = _baseline(args)
    before = _baseline_pictures(args, baseline, [scene.name for scene in loaded])
    if args.junit:
        _check_output_file(args.junit, "--junit")
    ci = CiOptions.from_environment(Path(args.junit) if args.junit else None, args.fail_undecided)
    wrong = ci.step_summary_error()
    if wrong:
        raise UsageError(f"$GITHUB_STEP_SUMMARY {shown(str(ci.step_summary))}: {wrong}")
    info = {"generated": now(), "tools": _tools(renderers), "precision": args.precision, "device": _device()}
    root = OutputFolder.of(out)
    folders = [root / name for name in unique_slugs(scene.name for scene in loaded)]
    root.check(INDEX_FILES)  # a link planted in -o: refused before any scene is rendered
    for folder in folders:
        folder.check()
    costs = [_cost(scene, args.size) for scene in loaded]
    befores = [before.get(scene.name) for scene in loaded]
    summaries = _run_all(specs, folders, args, renderers, costs, befores)
    result = write_index(out, summaries, info, None if args.update_baseline else baseline, args.fail_undecided)
    summary_written = emit(ci, result.summary, result.changes, str(result.index), sys.stdout, _write_making_folder)
    for line in _scene_lines(summaries) + console_lines(result.summary, result.changes, args.fail_undecided):
        print(log_line(line))
    if args.update_baseline:
        _update_baseline(args, baseline, result.summary, result.exit_code, root)
    print(log_line(f"report: {result.index} (exit {result.exit_code})"))
    return result.exit_code if summary_written or result.exit_code else EXIT_USAGE


def _scene_lines(summaries: list[dict]) -> list[str]:
    """What the run prints on stdout after its annotations: a line per scene (with why it was
    not checked, and each failed renderer's first line and the tail of its stderr); the
    changes against the baseline and the count of problems follow (``ci.console_lines``).
    Each is a plain line, never a workflow command: the caller prints it through
    :func:`~csgcheck.harness.report.log_text.log_line`."""
    lines = []
    for s in summaries:
        n_un = sum(1 for f in s["flags"] if f["verdict"] == "unexplained")
        n_und = sum(1 for f in s["flags"] if f["verdict"] == "undecided")
        fails = f", {len(s['failures'])} renderer(s) failed" if s["failures"] else ""
        undecided = f", {n_und} undecided" if n_und else ""
        counts = f"{len(s['flags'])} flag(s), {n_un} unexplained{undecided}{fails}"
        lines.append(f"{s['scene']:<12} {s['status']:<15} {counts}")
        unchecked = s.get("not_checked", {})
        if unchecked.get("scene"):
            lines.append(f"  not checked: {unchecked['scene']}")
        lines += [f"  {r} not checked: {why}" for r, why in unchecked.get("renderers", {}).items()]
        for r, why in s["failures"].items():  # each failure's first line and the tail of the tool's stderr
            first, *tail = why.splitlines() or [""]
            lines.append(f"  {r} FAILED: {first}")
            lines += [f"    | {line[:200]}" for line in tail[-8:]]
        # advice beside a renderer's unexplained flag (renderers/hints.py), once per renderer and hint
        hints = {(f["renderer"], h): None for f in s["flags"] for h in f.get("hints", ())}
        lines += [f"  hint for {r}: {h}" for r, h in hints]
    return lines


def _baseline(args) -> dict | None:
    """The baseline ``--baseline`` names, its shape checked (None: none, or none yet with
    ``--update-baseline``, which then creates it, and its folder)."""
    if args.update_baseline and not args.baseline:
        raise UsageError("--update-baseline needs --baseline FILE (where to store this run's summary)")
    if args.accept_failures and not args.update_baseline:
        raise UsageError("--accept-failures goes with --update-baseline (it lets a failing run be accepted)")
    path = Path(args.baseline) if args.baseline else None
    if path is None:
        return None
    if args.update_baseline:
        _check_output_file(args.baseline, "--baseline")
    if not path.is_file():
        if args.update_baseline:
            return None
        raise UsageError(f"baseline {args.baseline} does not exist (make one with --update-baseline)")
    try:
        baseline = json.loads(path.read_text())
    except (OSError, ValueError, RecursionError) as exc:  # ValueError: bad JSON, not UTF-8, 5000 digits
        raise UsageError(
            f"baseline {args.baseline}: cannot read it ({shown(str(exc) or 'nested too deeply')})"
        ) from None
    wrong = baseline_error(baseline)
    if wrong:
        raise UsageError(f"baseline {args.baseline}: {wrong}")
    return baseline


def _baseline_pictures(args, baseline: dict | None, names: list[str]) -> dict[str, dict[str, bytes]]:
    """The baseline's small pictures of the scenes ``names`` (scene -> renderer -> PNG), read
    before the run for the scene pages' before/after (:mod:`~csgcheck.harness.report.baseline_pictures`);
    with ``--update-baseline`` the folders they are written into are checked for planted links
    first (:meth:`~csgcheck.harness.report.output_dir.OutputFolder.check`)."""
    if not args.baseline:
        return {}
    folder = baseline_pictures.folder_of(args.baseline)
    scenes_ = (baseline or {}).get("scenes", [])
    if args.update_baseline:
        root = OutputFolder.of(folder)
        root.check(("*.png",))
        for name in baseline_pictures.scene_folders(scenes_, names).values():
            (root / name).check(("*.png",))
    wanted = set(names)
    out: dict[str, dict[str, bytes]] = {}
    for s in scenes_:
        if s["scene"] in wanted:
            pictures = {r: baseline_pictures.read(folder, rel) for r, rel in (s.get("pictures") or {}).items()}
            out[s["scene"]] = {r: data for r, data in pictures.items() if data is not None}
    return out


def _update_baseline(args, old: dict | None, summary: dict, code: int, report: OutputFolder) -> None:
    """Accept this run into ``--baseline`` (:func:`~csgcheck.harness.report.baseline.updated`:
    only the scenes and renderers it ran are replaced), with each scene's small pictures
    beside it, and print a line per scene; refused (one line, the run's exit code stands)
    when the run fails, unless ``--accept-failures``."""
    path = Path(args.baseline)
    if code != EXIT_OK and not args.accept_failures:
        print(
            log_line(
                f"baseline {path} not written: this run fails (exit {code}); fix what fails, or accept the run as "
                "it is with --accept-failures"
            )
        )
        return
    folder = baseline_pictures.folder_of(path)
    old_scenes = (old or {}).get("scenes", [])
    places = baseline_pictures.scene_folders(old_scenes, [s["scene"] for s in summary["scenes"]])
    writes: dict[str, bytes] = {}
    redrawn: dict[str, list[str]] = {}
    accepted = []
    for s in summary["scenes"]:
        pictures = {}
        for r, thumb in (s.get("pictures") or {}).items():
            rel = f"{places[s['scene']]}/{baseline_pictures.file_name(r)}"
            writes[rel] = baseline_pictures.read_thumbnail(report.path / s["folder"], thumb)
            pictures[r] = rel
            was = baseline_pictures.read(folder, rel)
            if was is not None and was != writes[rel]:
                redrawn.setdefault(s["scene"], []).append(r)
        accepted.append({**s, "pictures": pictures})
    update = updated({**summary, "scenes": accepted}, old, _gone, redrawn)
    root = OutputFolder.of(folder)
    for rel, data in writes.items():
        scene_folder, name = rel.split("/")
        (root / scene_folder).write(name, data)
    _write_making_folder(path, dumps(update.baseline))
    kept = {rel for s in update.baseline["scenes"] for rel in (s.get("pictures") or {}).values()}
    for rel in sorted({rel for s in old_scenes for rel in (s.get("pictures") or {}).values()} - kept):
        scene_folder, name = rel.split("/")
        (root / scene_folder).remove(name)
    for line in update.scenes:
        print(log_line(line.line()))
    print(log_line(f"baseline: {path} written, {len(update.baseline['scenes'])} scene(s), pictures in {folder}"))


def _gone(s: dict) -> str | None:
    """Why baseline scene ``s``, not run, leaves the baseline: its file (``source``, as the
    run that accepted it named it) is gone; a bundled scene never goes. None: it stays."""
    source = s.get("source")
    if not isinstance(source, str) or s["scene"] in scenes.bundled() or os.path.lexists(source):
        return None
    return f"its file {source} is gone"


def _check_output_file(path: str, option: str) -> Path:
    """``path`` as a file the run writes at its end, its folder made then when missing, as
    pytest makes ``--junitxml``'s (``_pytest/junitxml.py``, ``LogXML.pytest_sessionfinish``:
    ``os.makedirs(dirname, exist_ok=True)``): CI checks out no git-ignored ``reports/``.
    Checked before any work, nothing created: an existing folder as
    :func:`~csgcheck.harness.commands.common.check_output_file` checks it (a link, a device
    or a folder at ``path`` refused); a missing one's nearest existing ancestor must be a
    writable folder, and nothing on the way may be a dangling link."""
    p = Path(path)
    parent = p.absolute().parent
    if parent.is_dir():
        return check_output_file(path, option)
    ancestor = parent
    while not os.path.lexists(ancestor) and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        what = "is a dangling link" if ancestor.is_symlink() else "is not a folder"
        raise UsageError(f"{option} {shown(str(path))}: cannot make its folder ({ancestor} {what})")
    check_output_folder(ancestor, option)  # writable: a file is made there and removed
    return p


def _write_making_folder(path: Path, data: str | bytes) -> None:
    """Write ``path`` atomically (:func:`~csgcheck.harness.report.pages.write_atomic`), its
    folder made first when missing (checked before the run: :func:`_check_output_file`)."""
    try:
        Path(path).absolute().parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"{shown(str(path))}: cannot make its folder ({exc.strerror})") from None
    write_atomic(path, data)


def _request(args) -> RenderRequest:
    return RenderRequest(size=args.size, precision=args.precision)


def _cost(scene: scenes.Scene, size: tuple[int, int] | None) -> int:
    """A scene's expected work, to start the biggest first: its primitives times its pixels
    (the judge's searches go primitive by primitive over the picture)."""
    w, h = size or (scene.resolution.xres, scene.resolution.yres)
    return (len(scene.primitives) + 1) * w * h


def _run_all(
    specs, folders: list[OutputFolder], args, renderers, costs: list[int], befores: list
) -> list[dict[str, object]]:
    """Every scene's summary, in the order of ``specs``: in this process (``--jobs 1``), or as
    tasks of the Dask engine (:mod:`csgcheck.harness.engine.cluster`) that ``fuzz`` runs on too: an embedded
    cluster of ``--jobs`` workers, or the cluster at ``--scheduler``, the costliest scenes
    first (``costs``: longest processing time first, so that no big scene starts last and
    runs alone; ``befores``: the baseline's small pictures of each scene, for its page).
    Progress goes to stderr as each scene finishes, whatever order they finish in."""
    progress = Progress(len(specs), "report", "scene")
    try:
        if args.jobs <= 1 and not args.scheduler:
            summaries = []
            for spec, folder, before in zip(specs, folders, befores, strict=True):
                progress.note(str(spec))
                summary = scene_report(spec, folder, _request(args), renderers, progress=progress.note, before=before)
                summaries.append(summary)
                progress.advance(note=_done_note(summary))
            return summaries
        return _run_on_engine(specs, folders, args, renderers, progress, costs, befores)
    finally:
        progress.close()


def _done_note(summary: dict[str, object]) -> str:
    seconds = summary.get("timings", {}).get("total", 0.0)
    return f"{summary['scene']} {summary['status']} ({seconds:.1f} s)"


def _run_on_engine(
    specs, folders: list[OutputFolder], args, renderers, progress: Progress, costs: list[int], befores: list
) -> list[dict[str, object]]:
    """The scenes as Dask tasks (the report folder must be on a file system the workers see).
    A worker that dies has its task run again by the scheduler; one that dies every time is
    one line. Stopping the run (Ctrl-C, SIGTERM) closes the cluster: each worker ends its tools
    first (:class:`csgcheck.harness.engine.cluster.ToolsPlugin`)."""
    from dask.distributed import as_completed
    from distributed.scheduler import KilledWorker

    from csgcheck.harness.engine.cluster import engine

    try:
        with engine(args.scheduler, args.jobs) as eng:
            # submitted costliest first: a worker starts on what it is given first, before the
            # scheduler has seen the rest and their priorities
            order = sorted(range(len(specs)), key=lambda i: -costs[i])
            futures = {
                eng.client.submit(
                    scene_report,
                    specs[i],
                    folders[i],
                    _request(args),
                    renderers,
                    pure=False,
                    priority=costs[i],
                    before=befores[i],
                ): i
                for i in order
            }
            summaries: list[dict[str, object] | None] = [None] * len(specs)
            try:
                for fut in as_completed(futures):
                    summaries[futures[fut]] = summary = fut.result()
                    progress.advance(note=_done_note(summary))
            except KilledWorker:
                raise UsageError(
                    "a --jobs worker process ended unexpectedly (out of memory?); try fewer --jobs"
                ) from None
            return [s for s in summaries if s is not None]
    except OSError as exc:
        raise UsageError(f"--scheduler {args.scheduler}: cannot reach it ({exc})") from None


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "report",
        help="compare scenes every way and write the HTML report",
        description="Render each scene (default: every bundled one and scenes/own/) with the reference renderer, "
        "POV-Ray, OpenSCAD and the mesh caster, compare, flag and diagnose, and write an HTML report with a JSON "
        "summary. "
        "Exit 0 all agree, explained or undecided, 1 unexplained flag (or undecided with --fail-undecided) / "
        "metamorphic failure / regression, 2 usage or scene "
        "error, 3 a renderer failed, 4 a scene not checked (too little of its picture compared to say), 130 / 143 "
        "interrupted / terminated.",
        epilog="example: csgcheck report -o reports --baseline ci/baseline.json --junit reports/junit.xml --jobs 2",
    )
    p.add_argument(
        "scenes",
        nargs="*",
        metavar="SCENE",
        help=".rt files or bundled names (default: all bundled, then scenes/own/)",
    )
    p.add_argument("-o", "--output", default="reports", help="folder for the report (default: reports)")
    p.add_argument(
        "--baseline",
        metavar="FILE",
        help="the accepted run to compare with (a summary.json, kept in the repository, e.g. ci/baseline.json): "
        "a lost scene, renderer or metric, a new flag or a metric worse than its tolerance fails the run",
    )
    p.add_argument(
        "--update-baseline",
        action="store_true",
        help="accept this run into --baseline: the scenes and renderers it ran replace theirs, the others are "
        "kept (a scene whose file is gone is removed), the tolerances too; the scenes' small pictures go beside it "
        "(ci/baseline/SCENE/NAME.png); a line per scene says what changed. Refused when the run fails",
    )
    p.add_argument(
        "--accept-failures",
        action="store_true",
        help="with --update-baseline: accept a failing run too (exit 1, 3 or 4: its unexplained flags, failed "
        "renderers and scenes not checked become the baseline's; the run's exit code stands)",
    )
    p.add_argument(
        "--junit",
        metavar="FILE",
        help="write JUnit XML: a test case per scene and renderer (under GITHUB_ACTIONS=true, annotations and a "
        "job summary are written too)",
    )
    add_fail_undecided(p)
    p.add_argument(
        "--jobs",
        type=int_range(1, 256, "jobs"),
        default=1,
        metavar="N",
        help="scenes rendered in parallel: the workers of an embedded Dask cluster (1..256; 1: in this process)",
    )
    p.add_argument(
        "--size",
        type=ssim_size_arg,
        help=f"WxH for every scene (default each scene's XRES x YRES; W, H >= {SSIM_MIN_SIDE} for SSIM)",
    )
    add_renderer_options(p)
    add_precision(p, "of the reference renderer (default fp64)")
    p.add_argument(
        "--scheduler",
        type=scheduler_arg,
        metavar="ADDRESS",
        help="render the scenes on a running Dask cluster (tcp://HOST:8786) instead of --jobs processes",
    )
    add_max_memory(p)
    p.set_defaults(run=run)
