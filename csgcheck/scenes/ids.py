"""The special values of an ID map (``RenderOutput.ids``, ``RenderResult.ids``), one
definition for every stage: an ID map holds per pixel the index in ``Scene.primitives`` of
the primitive seen, or one of these.

The thesis's lamps are drawn as spheres of their INTENS (thesis §3.4), so a pixel may show a
lamp, which is no primitive; a tessellated renderer's palette decode may be unsure which
primitive a colour names (``translators.scad``), and the judge leaves such a pixel out.
"""

from __future__ import annotations

#: No surface: the ray leaves the scene.
BACKGROUND = -1
#: A lamp's sphere.
LAMP = -2
#: A pixel whose colour names no primitive for sure (left out of comparisons).
UNDECIDED = -3
#: A lamp in the renderer contract's 16-bit ``ids.png``, which holds each index + 1 (0 the
#: background): what ``csgcheck render --ids`` writes and ``renderers/external.py`` reads.
LAMP_PNG = 65535
