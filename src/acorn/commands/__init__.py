"""Sub-commands of the ``acorn`` CLI, one module each (see :mod:`acorn.cli`)."""
