"""A model on a target dataset: KITTI-format predictions and the evaluator's metrics.

Used by ``cornerpoint3d test``. The target's own data integration applies (its
``domain.json`` or the real-data preset); predictions are shifted back to the
target's points frame and written through each frame's calib. KITTI-like
targets (``eval_protocol: kitti``) are evaluated with the KITTI protocol after
dropping predictions whose centre is outside the image view (labels exist only
there); others with the overall protocol.

Evaluation range: by default (``eval_range="model"``) ground truth whose BEV
centre lies outside the model's point range is left out of the evaluation,
because the model never sees it: a CPU-scale model covering +-38.4 m would
otherwise be charged with every car out to 75 m. Paper-scale models cover
+-75.2 m, so the choice changes nothing for them. ``eval_range="all"`` keeps
every ground-truth object. The summary records which was used.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np
import torch
from torch import nn

from cornerpoint3d.data.formats.kitti import KittiObjects, as_written, write_kitti_file
from cornerpoint3d.data.domain import DomainInfo
from cornerpoint3d.data.integration import DataIntegration
from cornerpoint3d.data.sample import META_LABELS
from cornerpoint3d.engine.config import ExperimentConfig
from cornerpoint3d.engine.data_setup import evaluation_samples
from cornerpoint3d.engine.inference import FramePrediction, predict_frames, predict_frames_sharing
from cornerpoint3d.engine.samples import FrameSamples
from cornerpoint3d.geometry.calib import KittiCalib
from cornerpoint3d.engine.kitti_output import boxes_in_image, to_kitti_objects
from cornerpoint3d.engine.target_inputs import TargetInputs
from cornerpoint3d.io_utils import atomic_write_json

#: the labels as evaluated, one KITTI file per frame
GROUND_TRUTH_DIR = "ground_truth"
PREDICTIONS_DIR = "predictions"


@dataclass
class TargetRun:
    """Where and how to test.

    Attributes:
        data_root: the target dataset (KITTI layout).
        split: split name or frame-list path.
        preset: ``kitti``/``nuscenes``/``waymo`` for a dataset without ``domain.json``.
        limit: only the first N frames.
        batch_size, num_workers: inference loading.
        cs_definition: ``paper`` or ``released``.
        evaluate: also compute metrics (needs labels).
        eval_range: ``model`` (ground truth inside the model's BEV point range) or ``all``.
        ego_radius: ego / minimum-range removal in metres (``None``: the target's default).
        bootstrap: replicates of the 95 % bootstrap intervals over frames written into
            ``metrics.json`` (``metrics.bootstrap``; 0: none).
        point_features: float32 values per point of the target's ``.bin`` files (``None``: its
            ``domain.json``'s, else the preset's: kitti 4, nuscenes 5, waymo 6).
    """

    data_root: str
    split: Optional[str]
    preset: Optional[str] = None
    limit: Optional[int] = None
    batch_size: int = 4
    num_workers: int = 0
    cs_definition: str = "paper"
    evaluate: bool = True
    eval_range: str = "model"
    ego_radius: Optional[float] = None
    bootstrap: int = 0
    point_features: Optional[int] = None


def target_protocol(domain: Optional[DomainInfo], preset: Optional[str]) -> str:
    """``kitti`` or ``overall``: what the target's ``domain.json`` declares, else the preset's."""
    if domain is not None:
        return domain.eval_protocol
    return "kitti" if preset == "kitti" else "overall"


def target_detections(pred: FramePrediction, class_names: Sequence[str], fov_rule: bool,
                      image_size: Tuple[int, int]) -> Tuple[np.ndarray, KittiObjects]:
    """The detections of one frame the target keeps, as KITTI result objects, and their mask.

    With ``fov_rule`` (KITTI-like targets, whose labels exist only in image_2) a
    detection whose centre does not project into the image is dropped, as the
    released EdgeHead code does (``TEST.BOX_FILTER.FOV_FILTER`` in
    ``pcdet/datasets/kitti/kitti_dataset.py`` of Galaxy-ZRX/EdgeHead at commit c2c9bb8);
    without a calib the rule cannot apply. ``test`` and
    ``predict`` both write exactly these rows.
    """
    keep = np.ones(len(pred.boxes), dtype=bool)
    if fov_rule and pred.frame.calib is not None:
        keep = boxes_in_image(pred.frame.calib, pred.boxes, image_size)
    names = [class_names[i] for i in pred.labels[keep]]
    objects = to_kitti_objects(pred.boxes[keep], pred.scores[keep], names, pred.frame.calib, image_size)
    return keep, objects


def common_names(labels: Optional[KittiObjects], class_map: Dict[str, str]) -> Optional[KittiObjects]:
    """The label rows with their names mapped to the common names (Waymo ``Vehicle``, nuScenes
    ``car`` -> ``Car``), as the training data were, so the evaluator finds the model's classes."""
    if labels is None or len(labels) == 0:
        return labels
    mapped = np.array([class_map.get(str(n), str(n)) for n in labels.name], dtype=object)
    return dataclasses.replace(labels, name=mapped)


def labels_in_range(labels: KittiObjects, calib: Optional[KittiCalib], point_range) -> KittiObjects:
    """The label rows whose box centre lies inside ``point_range``'s BEV extent (points frame).

    DontCare rows are kept (they only suppress detections). Without a calib the
    labels are returned unchanged.
    """
    if calib is None or len(labels) == 0:
        return labels
    care = labels.name != "DontCare"
    centres = np.zeros((len(labels), 3))
    centres[care] = calib.camera_boxes_to_lidar(labels.camera_boxes()[care])[:, :3]
    x, y = centres[:, 0], centres[:, 1]
    inside = (x >= point_range[0]) & (x <= point_range[3]) & (y >= point_range[1]) & (y <= point_range[4])
    return labels.select(~care | inside)


def target_samples(cfg: ExperimentConfig, target: TargetRun, inputs: Optional[TargetInputs] = None
                   ) -> Tuple[FrameSamples, DataIntegration, int]:
    """``(samples, integration, loader workers)`` of ``target`` for a model of ``cfg``: with ``inputs``
    the kept samples of an earlier test where they are the same (loaded here: no worker)."""
    samples, integration = evaluation_samples(cfg.data, cfg.grid, target.data_root, target.split, target.preset,
                                              target.limit, ego_radius=target.ego_radius,
                                              point_features=target.point_features)
    if inputs is None:
        return samples, integration, target.num_workers
    return inputs.shared(target_source(target), integration, samples), integration, 0


def target_source(target: TargetRun) -> Tuple[Any, ...]:
    """What of ``target`` decides the frames read (the ``source`` of
    :func:`~cornerpoint3d.engine.target_inputs.inputs_key`)."""
    return (str(target.data_root), target.split, target.preset, target.limit, target.point_features)


class TargetOutputs:
    """One test's files in ``out_dir``, written as its frames' predictions come (:meth:`add`):
    ``predictions/*.txt``, and on :meth:`finish` with ``target.evaluate`` ``ground_truth/*.txt``
    (the labels exactly as evaluated: common names, inside the evaluation range; so that
    ``cornerpoint3d eval`` and ``eval compare`` on two models' predictions reproduce these
    metrics) and ``metrics.json``.

    ``out_dir`` is a folder its caller publishes as a whole once the test is done
    (``io_utils.replaced_directory``, which flushes its files first): the frame files are
    written in place, not each atomically."""

    def __init__(self, cfg: ExperimentConfig, target: TargetRun, out_dir: Path, samples: FrameSamples,
                 integration: DataIntegration):
        self.cfg, self.target, self.out_dir, self.integration = cfg, target, Path(out_dir), integration
        self.protocol = target_protocol(samples.dataset.domain, target.preset)
        self.fov_filter = self.protocol == "kitti" and cfg.eval.fov_filter_predictions
        self.image_size = tuple(integration.image_size)
        self.pred_dir = self.out_dir / PREDICTIONS_DIR
        self.pred_dir.mkdir(parents=True, exist_ok=True)
        self.frame_ids: List[str] = []
        self.gts: List[Optional[KittiObjects]] = []
        self.dets: List[KittiObjects] = []

    def add(self, p: FramePrediction) -> None:
        """Write one frame's predictions (and keep them and its labels for the evaluation)."""
        _, objects = target_detections(p, self.cfg.data.class_names, self.fov_filter, self.image_size)
        # evaluated as written, so that `eval` on the files gives metrics.json's numbers
        objects = as_written(objects)
        write_kitti_file(self.pred_dir / f"{p.frame.frame_id}.txt", objects, staged=True)
        self.frame_ids.append(p.frame.frame_id)
        gt = common_names(p.frame.meta.get(META_LABELS), self.integration.class_map)
        if gt is not None and self.target.eval_range == "model":
            gt = labels_in_range(gt, p.frame.calib, self.cfg.grid.point_range)
        self.gts.append(as_written(gt) if gt is not None else None)
        self.dets.append(objects)

    def finish(self) -> Dict[str, Any]:
        """Evaluate (with ``target.evaluate``), write the ground truth and ``metrics.json``; the summary."""
        target, integration = self.target, self.integration
        summary: Dict[str, Any] = {
            "frames": len(self.frame_ids), "detections": int(sum(len(d) for d in self.dets)),
            "protocol": self.protocol, "z_shift": integration.z_shift, "fov_filtered": self.fov_filter,
            "ego_radius": integration.ego_radius, "data": str(target.data_root),
            "split": str(target.split), "eval_range": target.eval_range,
            "model_point_range": list(self.cfg.grid.point_range), "metrics": None,
        }
        if not target.evaluate:
            return summary
        from cornerpoint3d.metrics.config import EvalConfig as MetricsConfig
        from cornerpoint3d.metrics.evaluate import evaluate_frames

        metrics_cfg = MetricsConfig(protocol=self.protocol, classes=tuple(self.cfg.data.class_names),
                                    cs_definition=target.cs_definition, alpha=self.cfg.eval.alpha)
        result = evaluate_frames(self.gts, self.dets, metrics_cfg, self.frame_ids)
        gt_dir = self.out_dir / GROUND_TRUTH_DIR
        gt_dir.mkdir(parents=True, exist_ok=True)
        for frame_id, gt in zip(self.frame_ids, self.gts):
            write_kitti_file(gt_dir / f"{frame_id}.txt", gt if gt is not None else KittiObjects.empty(), staged=True)
        report = result.to_json()
        if target.bootstrap:
            from cornerpoint3d.metrics.bootstrap import bootstrap_ap, interval_table_json
            from cornerpoint3d.metrics.frameset import FrameSet

            table = bootstrap_ap(FrameSet.from_objects(self.frame_ids, self.gts, self.dets), metrics_cfg,
                                 target.bootstrap)
            report["bootstrap"] = {"replicates": target.bootstrap, "seed": 0, "confidence": 0.95, "unit": "frames",
                                   "intervals": interval_table_json(table)}
        atomic_write_json(self.out_dir / "metrics.json", report)
        summary["metrics"] = result
        return summary


def evaluate_on_target(model: nn.Module, cfg: ExperimentConfig, target: TargetRun, out_dir: Path,
                       device: torch.device, inputs: Optional[TargetInputs] = None) -> Dict[str, Any]:
    """The model's :class:`TargetOutputs` on every frame of the target, finished; returns the summary.

    ``inputs``: the prepared frames of the earlier tests of this process, reused where this
    test's are the same (:mod:`cornerpoint3d.engine.target_inputs`; loaded here, without workers)."""
    samples, integration, num_workers = target_samples(cfg, target, inputs)
    outputs = TargetOutputs(cfg, target, out_dir, samples, integration)
    for p in predict_frames(model, samples, device, target.batch_size, num_workers):
        outputs.add(p)
    return outputs.finish()


def evaluate_sharing_first_stage(tests: Sequence[Tuple[nn.Module, ExperimentConfig, TargetRun, Path]],
                                 device: torch.device, inputs: TargetInputs) -> List[Dict[str, Any]]:
    """:func:`evaluate_on_target` of each ``(model, cfg, target, out_dir)``, the frames read and the
    first stage run once for all (:mod:`cornerpoint3d.models.detectors.shared_first_stage`): every
    test's files and summary are those it writes alone. The tests must read the same kept samples
    of ``inputs`` with one batch size, and their models share a first stage (a ValueError otherwise;
    :func:`cornerpoint3d.engine.first_stage_sharing.sharing_groups` forms such groups)."""
    prepared = [target_samples(cfg, target, inputs) for _, cfg, target, _ in tests]
    samples = prepared[0][0]
    if any(p[0] is not samples for p in prepared) or len({target.batch_size for _, _, target, _ in tests}) != 1:
        raise ValueError("tests that share a first stage must read the same frames in batches of one size")
    outputs = [TargetOutputs(cfg, target, out_dir, samples, integration)
               for (_, cfg, target, out_dir), (_, integration, _) in zip(tests, prepared)]
    models = [model for model, _, _, _ in tests]
    for frame in predict_frames_sharing(models, samples, device, tests[0][2].batch_size):
        for output, p in zip(outputs, frame):
            output.add(p)
    return [output.finish() for output in outputs]
