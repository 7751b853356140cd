"""The whole swarm: the in-process runner (``dias.sim``, ``dias-sim``), the Zenoh recorder
and report, the benchmark (``dias.bench``), studies (``dias.study``), results, figures and
the viewer (``dias.view``).  It imports the layers below it, never the reverse."""
