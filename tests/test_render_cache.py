"""The render cache: a render is made once, and a shaded render asked for after the ID-only
render of the same request reuses its ID map (POV-Ray's ID pass is not run again)."""

from __future__ import annotations

import numpy as np

from csgcheck import scenes
from csgcheck.harness.renderers import RenderCache
from csgcheck.harness.renderers.povray import PovRay
from csgcheck.scenes.request import RenderRequest

SIZE = (160, 100)


class Recorded(PovRay):
    """The real POV-Ray adapter, recording the requests it is asked to render."""

    def __init__(self):
        self.asked: list[RenderRequest] = []

    def render(self, scene, request):
        self.asked.append(request)
        return super().render(scene, request)


def test_a_shaded_render_after_its_id_only_render_runs_only_the_shaded_pass():
    scene = scenes.load("goruntu2")
    pov = Recorded()
    cache = RenderCache()
    request = RenderRequest(size=SIZE, nudge=1e-3)
    ids_only = cache.render(pov, scene, request.replace(shaded=False))
    both = cache.render(pov, scene, request)
    assert [(r.aovs, r.shaded) for r in pov.asked] == [(True, False), (False, True)]
    direct = PovRay().render(scene, request)
    assert ids_only.ok and both.ok and direct.ok
    np.testing.assert_array_equal(both.ids, ids_only.ids)
    np.testing.assert_array_equal(both.ids, direct.ids)
    np.testing.assert_array_equal(both.colour, direct.colour)
    assert cache.render(pov, scene, request) is both  # made once
    assert len(pov.asked) == 2


def test_an_id_only_render_is_served_by_the_shaded_render_of_the_same_request():
    scene = scenes.load("goruntu2")
    pov = Recorded()
    cache = RenderCache()
    both = cache.render(pov, scene, RenderRequest(size=SIZE))
    assert cache.render(pov, scene, RenderRequest(size=SIZE, shaded=False)) is both
    assert len(pov.asked) == 1
