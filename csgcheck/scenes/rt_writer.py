"""Writer of canonical ``.RT`` text: ``rt_reader.read_text(write_text(s)) == s``.

Canonical form: the thesis's block order (RESOLUTION, ENVIRONMENT, OBSERVER,
AMBIENTLIGHT, MATERIAL with its CHECK, LAMP, the primitives in model order,
CSG, END), one ``KEY = values`` per line, every key written (``ID`` and
``OUTFILE`` only when set), numbers in Python's shortest round-trip form.
"""

from __future__ import annotations

from pathlib import Path

from csgcheck.scenes.model import Box, Cone, Cylinder, Ground, Plane, Polygon, Primitive, Scene, Sphere


def _num(x: float) -> str:
    return repr(float(x))


def _vals(*xs: float) -> str:
    return " ".join(_num(x) for x in xs)


def _primitive_lines(p: Primitive) -> list[str]:
    lines = [p.kind]
    if isinstance(p, Sphere):
        lines += [f"LOC = {_vals(*p.loc)}", f"RADIUS = {_num(p.radius)}"]
    elif isinstance(p, Box):
        lines += [
            f"LOC = {_vals(*p.loc)}",
            f"V1 = {_vals(*p.v1)}",
            f"V2 = {_vals(*p.v2)}",
            f"V3 = {_vals(*p.v3)}",
        ]
    elif isinstance(p, (Cone, Cylinder)):
        lines += [
            f"LOC = {_vals(*p.loc)}",
            f"DIRECT = {_vals(*p.direct)}",
            f"RADIUS = {_num(p.radius)}",
            f"HEIGHT = {_num(p.height)}",
        ]
    elif isinstance(p, Plane):
        lines += [f"COEF = {_vals(*p.coef)}"]
    elif isinstance(p, Polygon):
        lines += [f"VERTEX = {_vals(*v)}" for v in p.vertices]
    else:
        assert isinstance(p, Ground)
    lines += [f"MATL = {p.matl}", f"NAME = {p.name}"]
    if p.id is not None:
        lines.append(f"ID = {p.id}")
    return lines


def write_text(scene: Scene, header: str | None = None) -> str:
    """Canonical ``.RT`` text of ``scene``; ``header`` lines become ``#`` comments at the top."""
    res, env, obs = scene.resolution, scene.environment, scene.observer
    out: list[str] = [f"# {line}".rstrip() for line in (header.splitlines() if header else [])]
    out.append("RESOLUTION")
    if res.outfile is not None:
        out.append(f"OUTFILE = {res.outfile}")
    out += [
        f"XRES = {res.xres}",
        f"YRES = {res.yres}",
        f"XPITCH = {_num(res.xpitch)}",
        f"YPITCH = {_num(res.ypitch)}",
        f"XRANGE = {_vals(*res.xrange)}",
        f"YRANGE = {_vals(*res.yrange)}",
        "ENVIRONMENT",
        f"LOCLWGT = {_vals(*env.loclwgt)}",
        f"REFLWGT = {_vals(*env.reflwgt)}",
        f"MINWGT = {_vals(*env.minwgt)}",
        f"MAXWGT = {_vals(*env.maxwgt)}",
        f"RDEPTH = {env.rdepth}",
        "OBSERVER",
        f"FLENGTH = {_num(obs.flength)}",
        f"OBSPOS = {_vals(*obs.obspos)}",
        f"ROTATE = {_num(obs.rotate)}",
        f"TILT = {_num(obs.tilt)}",
        "AMBIENTLIGHT",
        f"INTENS = {_vals(*scene.ambient.intens)}",
    ]
    for m in scene.materials:
        out += [
            "MATERIAL",
            f"TYPE = {m.type}",
            f"TEXTURE = {m.texture}",
            f"AMBRFL = {_vals(*m.ambrfl)}",
            f"DIFRFL = {_vals(*m.difrfl)}",
            f"SPCRFL = {_vals(*m.spcrfl)}",
            f"GLOSS = {_num(m.gloss)}",
        ]
        if m.check is not None:
            c = m.check
            out += [
                "CHECK",
                f"TILE1 = {_vals(*c.tile1)}",
                f"TILE2 = {_vals(*c.tile2)}",
                f"TILE = {_num(c.tile)}",
            ]
    for lamp in scene.lamps:
        out += [
            "LAMP",
            f"LOC = {_vals(*lamp.loc)}",
            f"RADIUS = {_num(lamp.radius)}",
            f"INTENS = {_vals(*lamp.intens)}",
        ]
    for p in scene.primitives:
        out += _primitive_lines(p)
    if scene.csg:
        out.append("CSG")
        out += [f"{c.left} {c.left_class} {c.right} {c.right_class} {c.op} {c.result}" for c in scene.csg]
    out.append("END")
    return "\n".join(out) + "\n"


def write(scene: Scene, path: str | Path, header: str | None = None) -> None:
    """Write ``scene`` as canonical ``.RT`` text to ``path`` (atomically)."""
    from csgcheck.scenes.images import write_bytes_atomic

    write_bytes_atomic(Path(path), write_text(scene, header).encode("ascii"))
