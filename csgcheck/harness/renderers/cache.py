"""One cache of renders for a run, keyed by (renderer, scene, request): the comparison, its
diagnoses (the nudged renders, the reference's variants) and the self-test all draw from it,
so a render is made once however many consumers ask for it. The key keeps only the request
fields the renderer honours (:func:`.interface.key`): POV-Ray's picture, rendered for the
clean comparison, serves every planted fault of the reference. A renderer that draws square
pixels only is rendered on a square grid holding the requested pixels (:mod:`.square`)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from csgcheck.harness.renderers import square
from csgcheck.harness.renderers.interface import Renderer, RenderOutput, key
from csgcheck.scenes import Scene
from csgcheck.scenes.request import RenderRequest


class RenderCache:
    """Renders made so far in this run (failures too: a tool that failed is not asked again)."""

    def __init__(self):
        self._outputs: dict[tuple, RenderOutput] = {}

    def _candidates(self, renderer: Renderer, scene: Scene, request: RenderRequest) -> list[tuple]:
        """Keys that serve ``request``: itself, and the same render with the shaded picture
        when only the ID map is asked for (POV-Ray's shaded render holds its ID pass too)."""
        keys = [key(renderer, scene, request)]
        if not request.shaded and "shaded" in renderer.honours:
            keys.insert(0, key(renderer, scene, request.replace(shaded=True)))
        return keys

    def peek(self, renderer: Renderer, scene: Scene, request: RenderRequest) -> RenderOutput | None:
        """The cached render that serves ``request``, or None (nothing is rendered)."""
        for k in self._candidates(renderer, scene, request):
            if k in self._outputs:
                return self._outputs[k]
        return None

    def render(self, renderer: Renderer, scene: Scene, request: RenderRequest) -> RenderOutput:
        """The render of ``scene`` by ``renderer`` for ``request``, made now if not cached."""
        found = self.peek(renderer, scene, request)
        if found is None:
            found = self._completed(renderer, scene, request) or square.render(renderer, scene, request)
            self._outputs[key(renderer, scene, request)] = found
        return found

    def _completed(self, renderer: Renderer, scene: Scene, request: RenderRequest) -> RenderOutput | None:
        """The render for ``request`` (ID map and shaded picture) made of the ID-only render
        of the same request, made already, and the shaded picture alone (POV-Ray's shaded
        pass, without its ID pass again: a nudged ID map the classification asked for, whose
        shaded picture the shading check then needs); None where there is no such render."""
        if not (request.shaded and request.aovs and {"shaded", "aovs"} <= renderer.honours):
            return None
        ids_only = self._outputs.get(key(renderer, scene, request.replace(shaded=False)))
        if ids_only is None or not ids_only.ok or ids_only.ids is None:
            return None
        colour = square.render(renderer, scene, request.replace(aovs=False))
        if not colour.ok:
            return colour
        return dataclasses.replace(colour, ids=ids_only.ids, seconds=ids_only.seconds + colour.seconds)

    def forget(self, drop: Callable[[str, RenderRequest], bool]) -> None:
        """Remove the renders for which ``drop(renderer name, request)`` is true (a self-test
        forgets each fault's renders once it is judged)."""
        self._outputs = {k: o for k, o in self._outputs.items() if not drop(k[0], k[2])}

    def outputs(self, name: str | None = None) -> list[RenderOutput]:
        """Every render made so far (of the renderer ``name``, or all)."""
        return [o for k, o in self._outputs.items() if name is None or k[0] == name]

    def __len__(self) -> int:
        return len(self._outputs)
