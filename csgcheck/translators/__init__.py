"""Translators from ``.RT`` scenes to POV-Ray SDL (:mod:`.pov`), OpenSCAD (:mod:`.scad`) and
manifold3d meshes (:mod:`.mesh`): pure emitters of text and meshes. Nothing here runs an
outside program; the harness's renderers (``csgcheck/harness/renderers``) run POV-Ray, OpenSCAD and
Embree on what they emit. The ID palette both OpenSCAD and the mesh use is :mod:`.palette`."""
