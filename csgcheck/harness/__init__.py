"""The harness: everything that renders a scene every way and judges it.

=================  ==============================================================
package            what it holds
=================  ==============================================================
:mod:`.renderers`  every renderer behind one interface, and each tool's limits
:mod:`.judge`      the comparison's stages, from prediction to verdict
:mod:`.engine`     one scene's run end to end, many on Dask, the watchdog
:mod:`.report`     the HTML report, the baseline, what CI reads, progress
:mod:`.fuzz`       random scenes, reduction, the fuzz run's page
:mod:`.studies`    self-test, metamorphic checks, stress, trade-off, suggest
:mod:`.commands`   one module per subcommand of the CLI (:mod:`.cli`)
=================  ==============================================================
"""
