"""The report: the HTML pages of a run (:mod:`.pages`, their pictures :mod:`.pictures`,
``templates/``), the baseline and what changed against it (:mod:`.baseline`), what CI reads
(:mod:`.ci`: JUnit XML, annotations, the job summary), and progress for a terminal or a log
(:mod:`.progress`)."""
