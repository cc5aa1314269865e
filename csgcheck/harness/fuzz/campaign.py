"""Differential fuzzing (issue 12): random scenes (:mod:`.generate`) rendered every way and
compared as ``csgcheck compare`` does; every crash, NaN, metamorphic failure, failed render or
unexplained flag is a *finding*, reduced (:mod:`.reduce`) to a small scene with the same
signature and written as soon as it is known.

The work runs on Dask (``dask.distributed``): an embedded ``LocalCluster`` of one worker per
core by default, or an existing cluster by its scheduler's address. Each scene is one task
keyed by its seed and index, so a worker that dies has its tasks run again elsewhere; results
stream back as they finish, and a run that is stopped keeps every finding already written.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import math
import time
import traceback
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from csgcheck import scenes
from csgcheck.harness.fuzz import generate, reduce
from csgcheck.harness.fuzz import page as fuzz_page
from csgcheck.harness.judge.compare import Comparison, compare
from csgcheck.harness.renderers import RenderCache, Renderer
from csgcheck.harness.report.output_dir import OutputFolder
from csgcheck.harness.report.pages import slug, write_scene
from csgcheck.harness.studies import metamorphic
from csgcheck.scenes import Scene
from csgcheck.scenes.request import RenderRequest

#: Times a task is tried again after its worker died or it raised (dask ``retries``).
RETRIES = 2


@dataclass(frozen=True)
class FuzzOptions:
    """One fuzz run.

    Attributes
    ----------
    seed : int
        The run's seed: scene ``i`` is ``generate.generate(seed, i)`` whoever renders it.
    count : int, optional
        Scenes to check (None with ``minutes``: as many as fit).
    minutes : float, optional
        Stop starting scenes after this long.
    renderers : tuple of Renderer
        The reference first (a generic program pays off here: ``raycast.Program.AUTO``).
    generator : GeneratorOptions
        What scenes are drawn (size, primitives, special configurations, scales).
    faults : frozenset of str
        Faults planted in the reference (to check that the fuzzer finds them).
    metamorphic : bool
        Run the metamorphic checks of each scene too.
    reduce_budget : int
        Most checks a reduction may make (0: no reduction).
    stop_after : int, optional
        Stop once this many distinct findings are written.
    start : int
        The first scene's index (``csgcheck fuzz --index I``: ``start`` I, ``count`` 1).
    """

    seed: int = 0
    count: int | None = 200
    minutes: float | None = None
    renderers: tuple[Renderer, ...] = ()
    generator: generate.GeneratorOptions = field(default_factory=generate.GeneratorOptions)
    faults: frozenset[str] = frozenset()
    metamorphic: bool = True
    reduce_budget: int = 40
    stop_after: int | None = None
    start: int = 0


@dataclass(frozen=True)
class Finding:
    """One reason a scene is a finding: its signature (what must still hold while it is
    reduced) and what was seen."""

    signature: tuple[str, ...]
    detail: str

    @property
    def key(self) -> str:
        return "/".join(self.signature)


@dataclass
class SceneResult:
    """What one scene gave."""

    index: int
    digest: str
    text: str
    findings: list[Finding]
    seconds: float
    primitives: int


def _kinds(scene: Scene, ids: np.ndarray) -> str:
    """The kinds of the primitives ``ids`` shows (``BOX+SPHERE``, ``background``, ``lamp``)."""
    out = set()
    for v in np.unique(ids).tolist():
        if v == -1:
            out.add("background")
        elif v == -2:
            out.add("lamp")
        elif 0 <= v < len(scene.primitives):
            out.add(scene.primitives[v].kind)
    return "+".join(sorted(out)) or "none"


def _flag_findings(cmp: Comparison) -> list[Finding]:
    """A finding per unexplained flag, signed as issue 12 defines it: the renderer pair, the
    category, the kinds of the primitives the flagged pixels show (in either picture), and
    the diagnosis; the flag's shape (region, edge band...) only in the detail."""
    out = []
    for f in cmp.unexplained:
        mask = f.mask if f.mask is not None else np.ones_like(cmp.ref.ids, bool)
        shown = [cmp.ref.ids[mask]]
        other = cmp.outputs.get(f.renderer)
        if other is not None and other.ids is not None:
            shown.append(other.ids[mask])
        kinds = _kinds(cmp.scene, np.concatenate(shown))
        code = f.diagnosis.name + (f":{f.term}" if f.term else "")
        signature = ("flag", f"ref/{f.renderer}", f.category.value, kinds, code)
        out.append(Finding(signature, f"{f.kind.value}, {f.area} px at {f.box}: {f.detail}"))
    return out


def check(scene: Scene, renderers: tuple[Renderer, ...], faults=frozenset(), with_metamorphic=True) -> list[Finding]:
    """Every finding of ``scene`` (an empty list: every renderer agrees, or is explained)."""
    request = RenderRequest(faults=faults).resolved(scene)
    try:
        cmp = compare(scene, request, renderers)
    except Exception as exc:  # a crash of the harness or the reference is a finding
        where = traceback.extract_tb(exc.__traceback__)[-1]
        loc = f"{Path(where.filename).name}:{where.name}"
        return [Finding(("crash", type(exc).__name__, loc), f"{type(exc).__name__}: {exc}")]
    out = []
    ref = cmp.ref
    bad = int((~np.isfinite(ref.colour)).sum() + (~np.isfinite(ref.depth)).sum())
    if bad:
        out.append(Finding(("nan", "ref", request.precision.value), f"{bad} NaN or infinite values in the reference"))
    for name, message in cmp.failures.items():
        first = message.splitlines()[0]
        reason = first.split(": ", 1)[-1].split(" (")[0][:60]
        out.append(Finding(("failure", name, reason), first))
    out += _flag_findings(cmp)
    if with_metamorphic and not out:
        for r in metamorphic.check(scene, request, cmp.renderers["ref"], cmp.cache):
            if not r.ok:
                out.append(Finding(("metamorphic", r.name), f"{r.outside_band} px outside the edge band differ"))
    unique = {f.signature: f for f in out}
    return list(unique.values())


def check_scene(seed: int, index: int, options: FuzzOptions) -> SceneResult:
    """The task of one scene: generate it, render it every way, compare (runs on a worker)."""
    t0 = time.perf_counter()
    scene = generate.generate(seed, index, options.generator)
    text = scenes.write_text(scene)
    findings = check(scene, options.renderers, options.faults, options.metamorphic)
    digest = hashlib.sha256(text.encode()).hexdigest()
    return SceneResult(index, digest, text, findings, time.perf_counter() - t0, len(scene.primitives))


@dataclass
class Reduced:
    """A finding reduced: the small scene's text and what it took."""

    signature: tuple[str, ...]
    text: str
    primitives_before: int
    primitives_after: int
    size_before: tuple[int, int]
    size_after: tuple[int, int]
    checks: int
    steps: list[str]


def _renderers_for(signature: tuple[str, ...], renderers: tuple[Renderer, ...]) -> tuple[Renderer, ...]:
    """The renderers a signature involves (the reference and the other one of a flag)."""
    if signature[0] == "flag":
        other = signature[1].split("/")[1]
        return tuple(r for r in renderers if r.name in ("ref", other))
    if signature[0] == "failure":
        return tuple(r for r in renderers if r.name in ("ref", signature[1]))
    return renderers


def reduce_finding(text: str, name: str, signature: tuple[str, ...], options: FuzzOptions) -> Reduced:
    """The task of one reduction: the scene of ``text`` shrunk while ``signature`` holds."""
    scene = dataclasses.replace(scenes.read_text(text, name), name=name)
    renderers = _renderers_for(signature, options.renderers)

    def holds(candidate: Scene) -> bool:
        found = check(candidate, renderers, options.faults, signature[0] == "metamorphic")
        return any(f.signature == signature for f in found)

    result = reduce.reduce(scene, holds, options.reduce_budget) if options.reduce_budget else None
    small = result.scene if result else scene
    res, small_res = scene.resolution, small.resolution
    return Reduced(
        signature,
        scenes.write_text(small),
        len(scene.primitives),
        len(small.primitives),
        (res.xres, res.yres),
        (small_res.xres, small_res.yres),
        result.checks if result else 0,
        result.steps if result else [],
    )


# ------------------------------------------------------------------ the run
@dataclass
class FuzzResult:
    """What a run found."""

    scenes: int = 0
    seconds: float = 0.0
    #: per signature key: its line of findings.json
    findings: dict[str, dict[str, object]] = field(default_factory=dict)
    #: every scene's index and digest, in index order (the same seed gives the same list)
    digests: list[tuple[int, str]] = field(default_factory=list)
    workers: int = 0
    #: the threads of all the workers: the scenes the run had under way at most
    threads: int = 0

    def to_json(self) -> dict[str, object]:
        return {
            "scenes": self.scenes,
            "seconds": self.seconds,
            "scenes_per_second": self.scenes / self.seconds if self.seconds else 0.0,
            "workers": self.workers,
            "threads": self.threads,
            "findings": list(self.findings.values()),
        }


class _Writer:
    """Writes a run's files as results come in: ``scenes.jsonl`` (a line per scene),
    ``findings.json`` (rewritten atomically after every change), per distinct finding a
    folder with ``original.rt``, ``reduced.rt`` and the reduced scene's page, and the run's
    ``index.html`` (:mod:`.fuzz_page`: rewritten with every finding, and every few seconds)."""

    #: Seconds between two rewrites of the index for scenes alone.
    INDEX_SECONDS = 2.0

    def __init__(self, out: Path, options: FuzzOptions, result: FuzzResult):
        self.out, self.options, self.result = out, options, result
        self.reducing_: dict[str, dict[str, object]] = {}
        self.written = 0.0
        self.dir = OutputFolder.of(out).make()  # written through no link (output_dir)
        self.log = self.dir.open_new("scenes.jsonl")  # kept open for the run
        self.index()

    def scene(self, r: SceneResult) -> None:
        line = {"index": r.index, "digest": r.digest, "seconds": round(r.seconds, 3), "primitives": r.primitives}
        line["findings"] = [f.key for f in r.findings]
        self.log.write(json.dumps(line) + "\n")
        self.log.flush()
        if time.monotonic() - self.written > self.INDEX_SECONDS:
            self.index()

    def reducing(self, entry: dict[str, object]) -> None:
        """A new finding, being reduced: listed at once with the command that shows it again."""
        folder = self.folder(str(entry["key"]))
        entry["folder"] = folder.name
        again = self.out.absolute() / "repro" / f"{entry['seed']}-{entry['index']}"
        entry["reproduce"] = fuzz_page.fuzz_command(self.options, int(entry["seed"]), int(entry["index"]), again)
        self.reducing_[str(entry["key"])] = entry
        self.index()

    def finding(self, result: FuzzResult, entry: dict[str, object]) -> None:
        result.findings[str(entry["key"])] = entry
        self.reducing_.pop(str(entry["key"]), None)
        self.dir.write("findings.json", json.dumps(result.to_json(), indent=2))
        self.index()

    def index(self, finished: bool = False) -> None:
        fuzz_page.write_index(self.out, self.options, self.result, self.reducing_, finished)
        self.written = time.monotonic()

    def folder(self, key: str) -> OutputFolder:
        return self.dir / slug(key.replace("/", "-"))

    def close(self) -> None:
        self.log.close()
        self.index(finished=True)


def _indices(options: FuzzOptions) -> Iterator[int]:
    i = options.start
    while options.count is None or i < options.start + options.count:
        yield i
        i += 1


def threads_per_worker(renderers: tuple[Renderer, ...]) -> int:
    """Scenes an embedded engine's worker runs at once: one, and two more for each renderer
    whose render mostly waits on an outside program (:attr:`Renderer.waits`), so that the
    core does other scenes' work meanwhile. POV-Ray beside the reference, 40 scenes at
    96x60 on 2 workers of this 2-core machine (``benchmarks/fuzz_rate.py``): 1.27 scenes/s
    with one thread a worker, 2.63 with two, 3.85 with three, 4.68 with four; each scene
    under way holds its pictures and its tools' processes, so no more than the wait asks
    for. The reference alone gains nothing from a second thread (26.9 and 24.4 scenes/s)."""
    return 1 + 2 * sum(1 for r in renderers if r.waits)


def run(
    options: FuzzOptions,
    out: Path,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: Callable[[FuzzResult], None] | None = None,
    client=None,
) -> FuzzResult:
    """Run the fuzzer into ``out`` (see the module docstring); ``client`` an existing Dask
    client to use (else one is made from ``scheduler`` / ``workers`` and closed after)."""

    from csgcheck.harness.engine.cluster import engine

    with contextlib.ExitStack() as stack:
        if client is None:
            threads = threads_per_worker(options.renderers)
            client = stack.enter_context(engine(scheduler, workers, threads=threads)).client
        return _run(options, out, client, progress)


def _run(options: FuzzOptions, out: Path, client, progress) -> FuzzResult:
    """:func:`run` on the Dask ``client``."""
    from dask.distributed import as_completed

    threads = sum(client.nthreads().values())
    result = FuzzResult(workers=len(client.scheduler_info().get("workers", {})), threads=threads)
    writer = _Writer(out, options, result)
    t0 = time.perf_counter()
    deadline = t0 + 60 * options.minutes if options.minutes else math.inf
    indices = _indices(options)
    window = 2 * max(threads, 2)  # tasks in flight: enough to keep every thread busy
    pending = as_completed()
    reductions: dict[str, dict[str, object]] = {}
    seen: dict[str, int] = {}

    def submit_next() -> bool:
        if time.perf_counter() > deadline or _done(options, result, reductions):
            return False
        i = next(indices, None)
        if i is None:
            return False
        key = f"fuzz-scene-{options.seed}-{i}-{_token(options)}"
        pending.add(client.submit(check_scene, options.seed, i, options, key=key, retries=RETRIES, pure=False))
        return True

    try:
        for _ in range(window):
            if not submit_next():
                break
        for future in pending:
            if future.cancelled():
                continue
            try:
                value = future.result()
            except Exception as exc:  # a task that failed every retry (a generator bug, a lost cluster)
                entry = {"key": f"task/{type(exc).__name__}", "detail": f"{future.key}: {exc}", "count": 1}
                writer.finding(result, entry)
                submit_next()
                continue
            if isinstance(value, SceneResult):
                result.scenes += 1
                result.digests.append((value.index, value.digest))
                writer.scene(value)
                for f in value.findings:
                    seen[f.key] = seen.get(f.key, 0) + 1
                    if f.key in result.findings:
                        result.findings[f.key]["count"] = seen[f.key]
                        writer.finding(result, result.findings[f.key])
                    elif f.key not in reductions and not _done(options, result, reductions):
                        reductions[f.key] = _first(f, value, options.seed)
                        folder = writer.folder(f.key)
                        folder.make().write("original.rt", value.text)
                        writer.reducing(reductions[f.key])
                        name = f"fuzz-{options.seed}-{value.index}"
                        pending.add(
                            client.submit(
                                reduce_finding, value.text, name, f.signature, options, retries=RETRIES, pure=False
                            )
                        )
                if _done(options, result, reductions):
                    client.cancel([f for f in pending.futures if f.key.startswith("fuzz-scene-")])
                else:
                    submit_next()
            else:  # a Reduced
                key = "/".join(value.signature)
                entry = reductions.pop(key)
                entry.update(
                    count=seen.get(key, 1),
                    primitives_before=value.primitives_before,
                    primitives_after=value.primitives_after,
                    size_before=list(value.size_before),
                    size_after=list(value.size_after),
                    reduction_checks=value.checks,
                    reduction_steps=value.steps,
                )
                _write_reduced(writer, key, value, options, entry)
                writer.finding(result, entry)
            result.seconds = time.perf_counter() - t0
            if progress:
                progress(result)
    finally:
        result.seconds = time.perf_counter() - t0
        writer.close()
        writer.dir.write("findings.json", json.dumps(result.to_json(), indent=2))
    result.digests.sort()
    return result


def _done(options: FuzzOptions, result: FuzzResult, reducing: dict[str, object]) -> bool:
    """Whether ``stop_after`` distinct findings are known (written or being reduced)."""
    return options.stop_after is not None and len(result.findings) + len(reducing) >= options.stop_after


def _token(options: FuzzOptions) -> str:
    """A short hash of the options, so that two runs on one cluster do not share task keys."""
    return hashlib.sha256(repr(options).encode()).hexdigest()[:8]


def _first(f: Finding, r: SceneResult, seed: int) -> dict[str, object]:
    return {
        "key": f.key,
        "signature": list(f.signature),
        "seed": seed,
        "index": r.index,
        "detail": f.detail,
        "count": 1,
    }


def _write_reduced(writer: _Writer, key: str, value: Reduced, options: FuzzOptions, entry: dict[str, object]) -> None:
    """``reduced.rt`` and the reduced scene's comparison page in the finding's folder."""
    folder = writer.folder(key)
    folder.make().write("reduced.rt", value.text)
    entry["folder"] = folder.name
    try:
        scene = dataclasses.replace(scenes.read_text(value.text, f"{folder.name}/reduced.rt"), name=key)
        renderers = _renderers_for(value.signature, options.renderers)
        entry["reproduce_reduced"] = fuzz_page.reduced_command(
            options, value.signature, renderers, folder.path / "reduced.rt", value.size_after
        )
        cmp = compare(scene, RenderRequest(faults=options.faults), renderers, cache=RenderCache())
        write_scene(cmp, folder)
        entry["previews"] = fuzz_page.write_previews(cmp, folder, value.signature)
    except Exception as exc:  # the page is a convenience; the reduced scene is the finding
        entry["page_error"] = f"{type(exc).__name__}: {exc}"
