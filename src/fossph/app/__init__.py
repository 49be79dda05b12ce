"""The application layer, shared by the ``fossph`` command and MPI runs: case files
(:mod:`~fossph.app.case`, :mod:`~fossph.app.expressions`, :mod:`~fossph.app.shapes` for the
``[domain]`` table of :mod:`fossph.shapes` domains), the observers that write a run's
output (:mod:`~fossph.app.observers`) and the memory budget (:mod:`~fossph.app.budget`)."""
