"""The fuzzer: random valid scenes (:mod:`.generate`), each rendered every way and judged, on
Dask (:mod:`.campaign`), every finding reduced to a small scene with the same signature
(:mod:`.reduce`) and listed on the run's page (:mod:`.page`)."""
