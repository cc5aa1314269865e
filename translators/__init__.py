"""Translators from ``.RT`` scenes to POV-Ray SDL (:mod:`.pov`), OpenSCAD (:mod:`.scad`) and
manifold3d meshes (:mod:`.mesh`, cast by Embree in :mod:`.meshcast`), and the runners
of the real tools (:mod:`.tools`)."""
