"""envcomplex: driving-environment complexity perception as a signal for AV research.

The library behind the paper by Zhang, Eskandarian and Du: class-weighted heat maps of
detections (:mod:`envcomplex.heatmap`), detectors (:mod:`envcomplex.detection`), the
sample store (:mod:`envcomplex.data`) and classification metrics (:mod:`envcomplex.metrics`).
"""

from envcomplex.heatmap import class_weight, heat_map, heat_maps, render_overlay
from envcomplex.metrics import ClassificationReport, classification_report
from envcomplex.seeding import seed_everything

__version__ = "0.1.0"

__all__ = [
    "ClassificationReport",
    "__version__",
    "class_weight",
    "classification_report",
    "heat_map",
    "heat_maps",
    "render_overlay",
    "seed_everything",
]
