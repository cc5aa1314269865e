"""The engine: one scene's run end to end (:mod:`.runs`), many of them on Dask, an embedded
LocalCluster or a scheduler by address (:mod:`.cluster`), and the watchdog that ends what a
run started if the run dies (:mod:`.watchdog`)."""
