"""``csgcheck report [SCENES...]``: compare every scene every way and write the HTML report,
its JSON summary and the comparison with a baseline."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from csgcheck import scenes
from csgcheck.harness.commands.common import (
    SSIM_MIN_SIDE,
    add_fail_undecided,
    add_max_memory,
    add_precision,
    add_renderer_options,
    check_aspect,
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
from csgcheck.harness.report.baseline import baseline_error, updated
from csgcheck.harness.report.ci import CiOptions, emit
from csgcheck.harness.report.log_text import log_line
from csgcheck.harness.report.output_dir import INDEX_FILES, OutputFolder
from csgcheck.harness.report.pages import EXIT_USAGE, now, unique_slugs, write_atomic, write_index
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
    renderers = chosen_renderers(args)
    for scene in loaded:
        check_aspect(scene, args.size, renderers)
    baseline = _baseline(args)
    if args.junit:
        check_output_file(args.junit, "--junit")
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
    summaries = _run_all(specs, folders, args, renderers, [_cost(scene, args.size) for scene in loaded])
    result = write_index(out, summaries, info, None if args.update_baseline else baseline, args.fail_undecided)
    if args.update_baseline:
        write_atomic(Path(args.baseline), json.dumps(updated(result.summary, baseline), indent=2))
    summary_written = emit(ci, result.summary, result.changes, str(result.index), sys.stdout, write_atomic)
    for line in _scene_lines(summaries, result.changes):
        print(log_line(line))
    print(log_line(f"report: {result.index} (exit {result.exit_code})"))
    return result.exit_code if summary_written or result.exit_code else EXIT_USAGE


def _scene_lines(summaries: list[dict], found) -> list[str]:
    """What the run prints on stdout after its annotations: a line per scene (with why it was
    not checked, and each failed renderer's first line and the tail of its stderr), then a
    line per change against the baseline. Each is a plain line, never a workflow command: the
    caller prints it through :func:`~csgcheck.harness.report.log_text.log_line`."""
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
    lines += [f"{c.severity.value}: {c.message}" for c in found]
    return lines


def _baseline(args) -> dict | None:
    """The baseline ``--baseline`` names, its shape checked (None: none, or none yet with
    ``--update-baseline``, which then creates it, and its folder)."""
    if args.update_baseline and not args.baseline:
        raise UsageError("--update-baseline needs --baseline FILE (where to store this run's summary)")
    path = Path(args.baseline) if args.baseline else None
    if path is None:
        return None
    if args.update_baseline:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UsageError(f"--baseline {args.baseline}: cannot make its folder ({exc.strerror})") from None
        check_output_file(args.baseline, "--baseline")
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


def _request(args) -> RenderRequest:
    return RenderRequest(size=args.size, precision=args.precision)


def _cost(scene: scenes.Scene, size: tuple[int, int] | None) -> int:
    """A scene's expected work, to start the biggest first: its primitives times its pixels
    (the judge's searches go primitive by primitive over the picture)."""
    w, h = size or (scene.resolution.xres, scene.resolution.yres)
    return (len(scene.primitives) + 1) * w * h


def _run_all(specs, folders: list[OutputFolder], args, renderers, costs: list[int]) -> list[dict[str, object]]:
    """Every scene's summary, in the order of ``specs``: in this process (``--jobs 1``), or as
    tasks of the Dask engine (:mod:`csgcheck.harness.engine.cluster`) that ``fuzz`` runs on too: an embedded
    cluster of ``--jobs`` workers, or the cluster at ``--scheduler``, the costliest scenes
    first (``costs``: longest processing time first, so that no big scene starts last and
    runs alone). Progress goes to stderr as each scene finishes, whatever order they finish
    in."""
    progress = Progress(len(specs), "report", "scene")
    try:
        if args.jobs <= 1 and not args.scheduler:
            summaries = []
            for spec, folder in zip(specs, folders, strict=True):
                progress.note(str(spec))
                summary = scene_report(spec, folder, _request(args), renderers, progress=progress.note)
                summaries.append(summary)
                progress.advance(note=_done_note(summary))
            return summaries
        return _run_on_engine(specs, folders, args, renderers, progress, costs)
    finally:
        progress.close()


def _done_note(summary: dict[str, object]) -> str:
    seconds = summary.get("timings", {}).get("total", 0.0)
    return f"{summary['scene']} {summary['status']} ({seconds:.1f} s)"


def _run_on_engine(
    specs, folders: list[OutputFolder], args, renderers, progress: Progress, costs: list[int]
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
        help="accept this run: write its summary to --baseline (keeping the baseline's tolerances)",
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
