"""The agent study: train agents with and without the complexity and compare how they drive.

- :mod:`envcomplex.study.compare`: the ``benchmarks.compare_agents`` command (its presets,
  options and resumable runs).
- :mod:`envcomplex.study.runs`: one (variant, seed) run: its spec, training, files.
- :mod:`envcomplex.study.summary`: intervals and paired differences of the variants.
- :mod:`envcomplex.study.report`: report.md, summary.json and the figures of one folder.
- :mod:`envcomplex.study.agent_study`: the study across its settings
  (``benchmarks.agent_study``).
- :mod:`envcomplex.study.risk`: does the complexity warn of a crash
  (``benchmarks.complexity_risk``), with its ROC statistics in :mod:`envcomplex.study.roc`.

It sits above ``agents`` and ``envs``; nothing below imports it.
"""
