"""The on-disk contracts between the parts: the dataset format and the one atomic writer.

``sim`` writes datasets and ``learning`` reads them; both import this package and nothing of
each other. ``dataset`` declares the dataset format and validates it, ``media`` checks an episode's
media files (PyAV, imported when needed), ``jsonfile`` reads JSON with errors that name the file,
``atomic`` is the one atomic writer, ``locking`` locks an output folder for one run (``fcntl``:
Linux and macOS), ``executors`` runs a run's episodes (local processes or Ray), ``errors`` holds
the errors a user can act on.
"""
