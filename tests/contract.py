"""What several tests share about running csgcheck: ``csgcheck render`` as a renderer of
one's own through the renderer contract, and the Dask engine's dashboard line on stderr."""

from __future__ import annotations

import sys

#: ``csgcheck render`` as the contract runs it (the README's walk-through, with this Python): a
#: renderer that is the reference, colour (16-bit linear) and IDs.
SELF_RENDER = (
    sys.executable,
    "-m",
    "csgcheck",
    "render",
    "{scene}",
    "--size",
    "{width}x{height}",
    "-o",
    "{out}/colour.png",
    "--16bit",
    "--ids",
    "{out}/ids.png",
)
#: How the engine's line giving its dashboard's address starts (``csgcheck.harness.engine.cluster.engine``).
DASHBOARD = "csgcheck: Dask dashboard: "


def apart_from_dashboard(stderr: str) -> tuple[list[str], str]:
    """A run's stderr split into the engine's dashboard lines and the rest."""
    lines = stderr.splitlines(keepends=True)
    dashboard = [line for line in lines if line.startswith(DASHBOARD)]
    return dashboard, "".join(line for line in lines if not line.startswith(DASHBOARD))
