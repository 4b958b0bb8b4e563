"""``python -m envcomplex.labels``: volunteers label 4 s segments; their agreement; labels.

Commands (each has ``--help``):

- ``template`` / ``check``: an empty labels CSV to fill by hand; validate one
  (:mod:`envcomplex.data.labels`).
- ``serve``: the labelling web app (:mod:`envcomplex.labels.app`) for a BDD100K root or a
  plain folder of videos; answers go to ``LABELS_DIR/logs/<volunteer>.jsonl``.
- ``export``: each volunteer's answers as the Table III CSV that ``prepare`` reads.
- ``agree``: kappa per pair, Krippendorff's alpha, level shares against Table II, and a
  confusion matrix between volunteers (:mod:`envcomplex.labels.agree`).
- ``merge``: one label per segment, and the segments to review
  (:mod:`envcomplex.labels.merge`).
"""

from __future__ import annotations

from envcomplex.labels.cli import main

__all__ = ["main"]
