"""The judge: what a comparison of a renderer's pictures with the reference's concludes.

A comparison goes through five stages, each a module (or two) of this package, in the order
the code reads in; a stage imports the stages before it and never one after it
(``tests/test_structure.py::test_the_judge_imports_only_downward`` reads the imports):

=====  ======================  ===========================================================
stage  modules                 what it does
=====  ======================  ===========================================================
0      :mod:`.flags`           the words of a verdict: categories, kinds, diagnoses, verdicts,
                               a :class:`~.flags.Flag`; and :mod:`.thresholds`, every number
                               the judge compares with, with its source
1      :mod:`.limits`          predict what must differ: a tool's documented limit as a
                               :class:`~.limits.Prediction`, where the eye lies, a precision
                               at the scene's coordinates
2      :mod:`.metrics`,        compare: SSIM, FLIP, ID agreement; silhouette displacement;
       :mod:`.silhouette`,     whether each picture shows the scene at all; a tessellated
       :mod:`.plausibility`,   renderer's allowance, granted from the scene and its meshes
       :mod:`.allowance`       measured against the true surface
3      :mod:`.regions`         find regions: the bands a renderer's own error allows (edge,
                               tessellation, slab, light path) and the connected regions left
4      :mod:`.diagnose`,       diagnose each region: coincident surfaces, precision, united
       :mod:`.witness`         surfaces, within deviations, shading terms; the scene against a
                               witness of the model it was imported from
5      :mod:`.compare`,        decide: run the stages for every renderer and give each flag
       :mod:`.cross`           its verdict and the scene its status (:func:`~.compare.compare`);
                               the renderers as one another's witnesses: disagreements
                               independent ones share, explanations witnessed or contradicted
=====  ======================  ===========================================================

The renderers' adapters (:mod:`csgcheck.harness.renderers`) say what the judge needs to know
of each tool through the protocol of :mod:`csgcheck.harness.renderers.predictor`; the judge
names no renderer.
"""

#: The judge's modules stage by stage, lowest first (the order of the table above).
STAGES: tuple[tuple[str, ...], ...] = (
    ("flags", "thresholds"),
    ("limits",),
    ("metrics", "silhouette", "plausibility", "allowance"),
    ("regions",),
    ("diagnose", "witness"),
    ("compare", "cross"),
)
