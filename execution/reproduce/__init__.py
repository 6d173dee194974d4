"""``tlfd reproduce``: the papers' tables and figures from fresh seeds, beside the published numbers.

- :mod:`execution.reproduce.stages`: the stage engine (a stage's key is a hash of the code, its
  config, its seed and its upstream stages' keys; a finished stage is never run again);
- :mod:`execution.reproduce.pipeline`: the stages, which call the library functions behind ``tlfd
  generate``, ``train``, ``evaluate``, ``rollout`` and the ``benchmarks/`` scripts;
- :mod:`execution.reproduce.published`: the three papers' published numbers, each cited;
- :mod:`execution.reproduce.report`: ``results.json``, ``REPORT.md`` and the plots;
- :mod:`execution.reproduce.readme`: the README's results table from a ``results.json``.
"""
