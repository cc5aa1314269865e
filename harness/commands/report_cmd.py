"""``csgcheck report [SCENES...]``: compare every scene every way and write the HTML report,
its JSON summary and the comparison with a baseline."""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import sys
import time
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import scenes
from scenes.request import RenderRequest

from ..errors import UsageError
from ..report import baseline_error, now, unique_slugs, write_atomic, write_index
from ..runs import init_worker, scene_job, scene_report, stop_worker
from .common import (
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

#: Seconds a stopped worker gets to end its scene's tools before it is killed.
WORKER_GRACE = 5.0


def _tools(renderers) -> str:
    return ", ".join(r.version() for r in renderers[1:])


def _device() -> str:
    from reference_renderer import build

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
    baseline = None
    if args.update_baseline and not args.baseline:
        raise UsageError("--update-baseline needs --baseline FILE (where to store this run's summary)")
    if args.update_baseline:
        check_output_file(args.baseline, "--baseline")
    if args.baseline and Path(args.baseline).is_file() and not args.update_baseline:
        try:
            baseline = json.loads(Path(args.baseline).read_text())
        except (OSError, ValueError, RecursionError) as exc:  # ValueError: bad JSON, not UTF-8, 5000 digits
            raise UsageError(
                f"baseline {args.baseline}: cannot read it ({shown(str(exc) or 'nested too deeply')})"
            ) from None
        wrong = baseline_error(baseline)
        if wrong:
            raise UsageError(f"baseline {args.baseline}: {wrong}")
    elif args.baseline and not args.update_baseline:
        raise UsageError(f"baseline {args.baseline} does not exist (make one with --update-baseline)")
    info = {"generated": now(), "tools": _tools(renderers), "precision": args.precision, "device": _device()}
    folders = [out / name for name in unique_slugs(scene.name for scene in loaded)]
    summaries = _run_all(specs, folders, args, renderers)
    result = write_index(out, summaries, info, baseline, args.fail_undecided)
    if args.update_baseline and args.baseline:
        write_atomic(Path(args.baseline), json.dumps(result.summary, indent=2))
    for s in summaries:
        n_un = sum(1 for f in s["flags"] if f["verdict"] == "unexplained")
        n_und = sum(1 for f in s["flags"] if f["verdict"] == "undecided")
        fails = f", {len(s['failures'])} renderer(s) failed" if s["failures"] else ""
        undecided = f", {n_und} undecided" if n_und else ""
        print(f"{s['scene']:<12} {s['status']:<15} {len(s['flags'])} flag(s), {n_un} unexplained{undecided}{fails}")
        for r, why in s["failures"].items():  # each failure's first line and the tail of the tool's stderr
            first, *tail = why.splitlines()
            print(f"  {r} FAILED: {first}")
            for line in tail[-8:]:
                print(f"    | {line[:200]}")
    for r in result.regressions:
        print(f"regression: {r}")
    print(f"report: {result.index} (exit {result.exit_code})")
    return result.exit_code


def _request(args) -> RenderRequest:
    return RenderRequest(size=args.size, precision=args.precision)


def _run_all(specs, folders: list[Path], args, renderers) -> list[dict[str, object]]:
    from tqdm import tqdm

    steps_per_scene = len(renderers) + 1
    bar = tqdm(
        total=len(specs) * steps_per_scene, desc="report", unit="step", file=sys.stderr, disable=not sys.stderr.isatty()
    )
    try:
        if args.jobs <= 1 and not args.scheduler:
            summaries = []
            for spec, folder in zip(specs, folders, strict=True):
                bar.set_postfix_str(str(spec))
                summaries.append(scene_report(spec, folder, _request(args), renderers, progress=lambda _: bar.update()))
            return summaries
        if args.scheduler:
            return _run_on_dask(specs, folders, args, renderers, lambda: bar.update(steps_per_scene))
        return _run_parallel(specs, folders, args, renderers, lambda: bar.update(steps_per_scene))
    finally:
        bar.close()


def _run_parallel(specs, folders: list[Path], args, renderers, done) -> list[dict[str, object]]:
    """The scenes in ``args.jobs`` worker processes. Whatever stops the report (SIGTERM,
    Ctrl-C, a scene's error) stops the workers too, and their tools with them."""
    ctx = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=args.jobs, mp_context=ctx, initializer=init_worker, initargs=(os.getpid(),))
    futures: list[Future] = []
    try:
        for spec, folder in zip(specs, folders, strict=True):
            futures.append(pool.submit(scene_job, spec, str(folder), _request(args), renderers))
        summaries = []
        for fut in futures:
            summaries.append(fut.result())
            done()
    except BrokenProcessPool:
        _stop_pool(pool, futures)
        raise UsageError("a --jobs worker process ended unexpectedly (out of memory?); try fewer --jobs") from None
    except BaseException:
        _stop_pool(pool, futures)
        raise
    pool.shutdown()
    return summaries


def _run_on_dask(specs, folders: list[Path], args, renderers, done) -> list[dict[str, object]]:
    """The scenes as tasks of the Dask cluster at ``args.scheduler`` (the report folder must be
    on a file system its workers see); a task whose worker dies is run again elsewhere."""
    from ..fuzz import connect

    try:
        client = connect(args.scheduler)
    except OSError as exc:
        raise UsageError(f"--scheduler {args.scheduler}: cannot reach it ({exc})") from None
    try:
        futures = [
            client.submit(scene_report, spec, str(folder.absolute()), _request(args), renderers, pure=False, retries=2)
            for spec, folder in zip(specs, folders, strict=True)
        ]
        summaries = []
        for fut in futures:
            summaries.append(fut.result())
            done()
        return summaries
    finally:
        client.close()


def _stop_pool(pool: ProcessPoolExecutor, futures: list[Future]) -> None:
    """Ask every worker to stop (:func:`runs.stop_worker`: each ends its tools), kill those
    still there after :data:`WORKER_GRACE` seconds, and shut the
    pool down."""
    # no future is cancelled here: the pool's manager thread sets BrokenProcessPool on every
    # pending future when a worker ends, and on Python 3.11 that raises InvalidStateError (a
    # thread traceback on stderr) for one already cancelled (CPython 3.11.7
    # Lib/concurrent/futures/process.py:499, ``terminate_broken``)
    # ProcessPoolExecutor has no public way to end running workers (before Python 3.14)
    workers = list((getattr(pool, "_processes", None) or {}).values())
    for w in workers:
        if w.is_alive():
            stop_worker(w.pid)
    deadline = time.monotonic() + WORKER_GRACE
    for w in workers:
        w.join(max(0.0, deadline - time.monotonic()))
    for w in workers:
        if w.is_alive():
            w.kill()
            w.join()
    pool.shutdown(wait=True, cancel_futures=True)


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "report",
        help="compare scenes every way and write the HTML report",
        description="Render each scene (default: every bundled one and scenes/own/) with the reference renderer, "
        "POV-Ray, OpenSCAD and the mesh caster, compare, flag and diagnose, and write an HTML report with a JSON "
        "summary. "
        "Exit 0 all agree, explained or undecided, 1 unexplained flag (or undecided with --fail-undecided) / "
        "metamorphic failure / regression, 2 usage or scene "
        "error, 3 a renderer failed, 130 / 143 interrupted / terminated.",
        epilog="example: csgcheck report -o reports --baseline reports/baseline.json --jobs 2",
    )
    p.add_argument(
        "scenes",
        nargs="*",
        metavar="SCENE",
        help=".rt files or bundled names (default: all bundled, then scenes/own/)",
    )
    p.add_argument("-o", "--output", default="reports", help="folder for the report (default: reports)")
    p.add_argument("--baseline", metavar="FILE", help="summary.json of an earlier run to compare with")
    p.add_argument("--update-baseline", action="store_true", help="write this run's summary to --baseline")
    add_fail_undecided(p)
    p.add_argument(
        "--jobs",
        type=int_range(1, 256, "jobs"),
        default=1,
        metavar="N",
        help="scenes rendered in parallel processes (1..256)",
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
