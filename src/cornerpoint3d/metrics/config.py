"""Evaluation settings: protocol, classes, metrics, G_cs definition, alpha and match thresholds."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, Optional, Tuple, Union

from cornerpoint3d.geometry.closer_surface import CS_DEFINITIONS
from cornerpoint3d.metrics.similarity import METRICS

PROTOCOLS = ("kitti", "overall")
DEFAULT_CLASSES = ("Car", "Pedestrian", "Cyclist")
CS_METRICS = ("cs_bev", "cs_abs")

#: BEV / 3D IoU thresholds per class (KITTI's strict set); other classes get 0.7.
DEFAULT_IOU_THRESHOLDS: Dict[str, float] = {"car": 0.7, "pedestrian": 0.5, "cyclist": 0.5, "van": 0.7,
                                            "person_sitting": 0.5, "truck": 0.7}
#: CS thresholds of the paper (CS-ABS@0.7, CS-BEV@0.5), for every class.
DEFAULT_CS_THRESHOLDS: Dict[str, float] = {"cs_abs": 0.7, "cs_bev": 0.5}

#: The released code's hidden CS match gate: 3D IoU must exceed this.
RELEASED_CS_GATE_3D_IOU = 0.5


@dataclass
class MatchThresholds:
    """Minimum similarity for a match, per metric and class.

    ``overrides`` maps ``(metric, class_or_None)`` to a value; a class-specific
    override wins over a metric-wide one, which wins over the defaults
    (:data:`DEFAULT_IOU_THRESHOLDS`, :data:`DEFAULT_CS_THRESHOLDS`).
    """

    overrides: Dict[Tuple[str, Optional[str]], float] = field(default_factory=dict)

    def get(self, metric: str, cls: str) -> float:
        if (metric, cls.lower()) in self.overrides:
            return self.overrides[(metric, cls.lower())]
        if (metric, None) in self.overrides:
            return self.overrides[(metric, None)]
        if metric in DEFAULT_CS_THRESHOLDS:
            return DEFAULT_CS_THRESHOLDS[metric]
        return DEFAULT_IOU_THRESHOLDS.get(cls.lower(), 0.7)

    def set(self, metric: str, value: float, cls: Optional[str] = None) -> None:
        if metric not in METRICS:
            raise ValueError(f"unknown metric {metric!r}; known: {', '.join(METRICS)}")
        self.overrides[(metric, None if cls is None else cls.lower())] = float(value)


@dataclass
class EvalConfig:
    """What to evaluate and how.

    Attributes:
        protocol: ``kitti`` (difficulties easy/moderate/hard) or ``overall``
            (no difficulty filter; bands overall / 0-30m / 30-50m / 50m+).
        classes: class names as in the label files (compared case-insensitively).
        metrics: any of ``bev``, ``3d``, ``cs_bev``, ``cs_abs``.
        cs_definition: ``paper`` (default) or ``released`` (see ``geometry.closer_surface``).
        alpha: the CS penalty ratio (paper default 1).
        thresholds: match thresholds.
        cs_gate_3d_iou: extra CS match gate (3D IoU must exceed it); ``"auto"``
            = 0.5 for ``released`` and none for ``paper``; ``None`` = no gate.
    """

    protocol: str = "kitti"
    classes: Tuple[str, ...] = DEFAULT_CLASSES
    metrics: Tuple[str, ...] = METRICS
    cs_definition: str = "paper"
    alpha: float = 1.0
    thresholds: MatchThresholds = field(default_factory=MatchThresholds)
    cs_gate_3d_iou: Union[float, None, str] = "auto"

    def __post_init__(self) -> None:
        if self.protocol not in PROTOCOLS:
            raise ValueError(f"protocol must be one of {PROTOCOLS}, got {self.protocol!r}")
        if self.cs_definition not in CS_DEFINITIONS:
            raise ValueError(f"cs definition must be one of {CS_DEFINITIONS}, got {self.cs_definition!r}")
        bad = [m for m in self.metrics if m not in METRICS]
        if bad or not self.metrics:
            raise ValueError(f"unknown metric(s) {bad}; known: {', '.join(METRICS)}")
        if not self.classes:
            raise ValueError("no class to evaluate")
        if not (self.alpha >= 0.0) or self.alpha == float("inf"):
            raise ValueError(f"alpha must be a finite number >= 0, got {self.alpha}")
        self.classes = tuple(self.classes)
        self.metrics = tuple(self.metrics)

    def gate(self) -> Optional[float]:
        """The effective CS match gate (3D IoU), or ``None``."""
        if self.cs_gate_3d_iou == "auto":
            return RELEASED_CS_GATE_3D_IOU if self.cs_definition == "released" else None
        return None if self.cs_gate_3d_iou is None else float(self.cs_gate_3d_iou)
