"""What every renderer's documented limits share (issue 10; issue 21 moved each tool's own
to its adapter: ``csgcheck/harness/renderers/povray_limits.py``, ``openscad_limits.py``).

A documented numeric limit of a tool that makes a correct scene render differently is
computed, before comparing, from the scene and the reference's AOVs, as the silhouette band
is: the pixels where that tool *must* differ from an exact renderer (a :class:`Prediction`).
A disagreement there is predicted, not flagged, and the report shows the share of the
picture under each prediction with the number that proves it (the reference's ray parameter
beyond the cut-off, the coordinates' magnitude against the tool's precision). A prediction
covers only what its cause requires: a test checks the far-distance region against the
pixels whose reference t exceeds the cut-off.

The adapters' predictor objects (``csgcheck/harness/renderers/predictor.py``) make the predictions
and, after comparing, the explanations; the judge (``csgcheck/harness/judge/compare.py``) applies them to
whichever renderer carries them, by no renderer's name. Here: the prediction itself, where
the eye lies (inside which primitives and solids: POV-Ray's rules inside a solid and
OpenCSG's camera inside the model both start there), and how far a renderer of a given
relative precision may misplace a surface at a scene's coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from csgcheck.scenes import Camera, Scene


@dataclass
class Prediction:
    """Pixels where a renderer must differ from an exact one, and why.

    Attributes
    ----------
    limit : Enum
        Which documented limit (an adapter's enum: ``PovLimit``, ``ScadLimit``).
    renderer : str
        The renderer it is predicted for.
    mask : (H, W) bool
    evidence : str
        The numbers of this scene that put these pixels under it.
    source : str
        Where the limit is documented (the tool's source file and line, or its manual).
    emulated : bool
        Whether the renderer is still compared here, with the reference under the tool's
        rule standing in for the exact picture (POV-Ray's tolerances, its shading inside a
        solid): a fault of the reference still shows, so the self-test counts these pixels
        witnessed. Otherwise the renderer cannot show the exact picture here at all (beyond
        its maximum distance, outside its clipping planes).
    witness : str
        What the renderers independent of this one say of these pixels, once all are
        compared (``judge/cross.py``: "witnessed by ...", "no witness ..."); a prediction
        is no flag, so it only informs.
    """

    limit: Enum
    renderer: str
    mask: np.ndarray = field(repr=False)
    evidence: str
    source: str = ""
    emulated: bool = False
    witness: str = ""

    @property
    def share(self) -> float:
        return float(self.mask.mean())

    def to_json(self) -> dict[str, object]:
        return {
            "limit": self.limit.name,
            "renderer": self.renderer,
            "pixels": int(self.mask.sum()),
            "share": self.share,
            "evidence": self.evidence,
            "source": self.source,
            "emulated": self.emulated,
            "witness": self.witness,
        }


def primitives_around_eye(scene: Scene) -> list[str]:
    """The names of the primitives whose solid contains the eye (OpenCSG renders the
    normalised CSG tree's primitives one by one, so any of them counts, a subtracted one
    the most: OpenCSG doc/index.html, camera inside of subtracted primitives)."""
    from csgcheck.scenes.inside import inside_primitive

    eye = np.array([scene.observer.obspos], float)
    return [p.name for p in scene.primitives if inside_primitive(p, eye)[0]]


def contains_eye(scene: Scene, tree) -> bool:
    """Whether the solid ``tree`` (a ``csg.Tree`` of ``scene``) contains the eye (``OBSPOS``)."""
    from csgcheck.scenes.inside import inside_tree

    return bool(inside_tree(scene, tree, np.array([scene.observer.obspos], float))[0])


def roots_around_eye(scene: Scene) -> list:
    """The top-level solids (``csg.forest``) that contain the eye."""
    from csgcheck.scenes import csg

    return [tree for tree in csg.forest(scene) if contains_eye(scene, tree)]


def solids_around_eye(scene: Scene) -> list[str]:
    """The names of the primitives of the top-level solids that contain the eye."""
    from csgcheck.scenes import csg

    return [scene.primitives[leaf.index].name for tree in roots_around_eye(scene) for leaf in csg.leaves(tree)]


def eye_z(scene: Scene, size, ref) -> np.ndarray:
    """Distance of each visible hit along the view axis (OpenGL's eye-space depth)."""
    cam = Camera.from_scene(scene, size)
    d = cam.ray_directions()
    return ref.depth * (d @ np.array(cam.forward))


def coordinate_magnitude(scene: Scene) -> float:
    """Largest coordinate magnitude of the eye and the finite primitives."""
    from csgcheck.scenes.geometry import scene_extent

    return scene_extent(scene)[1]


def precision_units(relative: float, scene: Scene) -> float:
    """How far (scene units) a renderer of relative precision ``relative`` (its adapter's
    ``relative_precision``) may misplace a surface at this scene's coordinates: below this,
    it cannot say which of two surfaces comes first."""
    return relative * coordinate_magnitude(scene)
