"""Which of a process's tests may run through one first stage (``study run --jobs N``).

A study tests a one-stage detector and the EdgeHead stages built on it on the same target;
their first stages are one and the same frozen detector, so a worker runs the frames through
it once for all of them (:class:`~cornerpoint3d.models.detectors.shared_first_stage.SharedFirstStage`,
:func:`cornerpoint3d.engine.api.test_resolved`), and each test writes exactly what it writes
alone. Tests may share when they

- read the same frames prepared the same way: the key of
  :func:`~cornerpoint3d.engine.target_inputs.inputs_key` (target, integration, voxelizer, classes),
  in batches of one size on one device;
- declare the same first stage (as ``train --init`` checks it: model, grid, classes, point
  features), but for the keys that only decode the dense head's maps (``model.head.*`` of
  :data:`~cornerpoint3d.engine.config.TEST_TIME_KEYS`);
- and the same first-stage weights (:func:`~cornerpoint3d.models.detectors.shared_first_stage.same_first_stage`;
  a checkpoint stored in float16 has other weights than the float32 first stage it started from).
"""

from __future__ import annotations

import json
from typing import TYPE_CHECKING, Any, Dict, List, Sequence

from cornerpoint3d.engine.config import TEST_TIME_KEYS, ExperimentConfig
from cornerpoint3d.engine.data_setup import evaluation_samples
from cornerpoint3d.engine.initial_weights import first_stage_view
from cornerpoint3d.engine.target_eval import TargetRun, target_source
from cornerpoint3d.engine.target_inputs import inputs_key
from cornerpoint3d.models.detectors.shared_first_stage import same_first_stage

if TYPE_CHECKING:
    from cornerpoint3d.engine.api import ResolvedTest

#: the dense head's keys that change its decoding only, not its maps
_DECODING_KEYS = tuple(k.split(".", 2)[2] for k in TEST_TIME_KEYS if k.startswith("model.head."))


def first_stage_config(cfg: ExperimentConfig) -> Dict[str, Any]:
    """The config of the maps a model's first stage computes: the first stage it declares
    (:func:`~cornerpoint3d.engine.initial_weights.first_stage_view`: no RoI stage, no label)
    without the dense head's decoding keys."""
    view = first_stage_view(cfg)
    head = view["model"].get("head")
    if isinstance(head, dict):
        for key in _DECODING_KEYS:
            head.pop(key, None)
    return view


def inference_key(cfg: ExperimentConfig, target: TargetRun, device: Any) -> str:
    """What the frames a test feeds its first stage depend on, and that stage's config (see the module doc)."""
    samples, integration = evaluation_samples(cfg.data, cfg.grid, target.data_root, target.split, target.preset,
                                              target.limit, ego_radius=target.ego_radius,
                                              point_features=target.point_features)
    return json.dumps({"inputs": inputs_key(target_source(target), integration, samples),
                       "batch_size": target.batch_size, "device": str(device),
                       "first_stage": first_stage_config(cfg)}, sort_keys=True, default=str)


def sharing_groups(runs: Sequence["ResolvedTest"]) -> List[List[int]]:
    """The indices of ``runs`` in groups that may share a first stage (see the module doc), each
    group in the order of ``runs`` and the groups in the order of their first members."""
    groups: List[List[int]] = []
    keys: List[str] = []
    for i, run in enumerate(runs):
        key = inference_key(run.cfg, run.target, run.device)
        for group, group_key in zip(groups, keys):
            if key == group_key and same_first_stage(runs[group[0]].model, run.model):
                group.append(i)
                break
        else:
            groups.append([i])
            keys.append(key)
    return groups
