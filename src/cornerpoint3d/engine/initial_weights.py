"""``train.init_from`` / ``train --init CKPT``: start a run from another run's weights.

- A two-stage config (``model.roi_head``) needs it: the checkpoint is its first stage, a
  one-stage run whose config declares the same first stage (the model without its RoI head,
  the grid, the classes and point features; ``model.name`` and ``description`` are labels and
  may differ). Its weights load into ``first_stage`` completely or not at all.
- A one-stage config may name a checkpoint of the same model (e.g. to fine-tune on another
  source); every weight must fit.

Anything else is refused with one line naming the checkpoint and the first difference: never a
silent partial load.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Optional, Union

from torch import nn

from cornerpoint3d.config_schema import to_dict
from cornerpoint3d.engine.checkpoint import load_checkpoint
from cornerpoint3d.engine.config_diff import first_difference
from cornerpoint3d.errors import InputError

PathLike = Union[str, Path]


def first_stage_view(cfg) -> dict:
    """What a first stage is defined by, as plain data."""
    model = to_dict(cfg.model.first_stage())
    model.pop("name", None)
    return {"model": model, "grid": to_dict(cfg.grid), "class_names": list(cfg.data.class_names),
            "point_features": cfg.data.point_features}


def first_stage_difference(cfg, stored) -> Optional[str]:
    """Dotted key where the first stage declared by ``cfg`` differs from the one-stage config
    ``stored`` (both ``ExperimentConfig``), or None."""
    return first_difference(first_stage_view(stored), first_stage_view(cfg))


def check_initial_config(config: Mapping[str, Any], path: PathLike):
    """Refuse ``path`` as ``train.init_from`` of the plain-dict ``config`` when their configs do not
    fit (module doc); returns the loaded checkpoint."""
    from cornerpoint3d.engine.config import stored_experiment

    cfg = stored_experiment(config)
    if not Path(path).is_file():
        raise InputError("train.init_from: no such checkpoint", path)
    ckpt = load_checkpoint(path)
    stored = stored_experiment(ckpt["config"], source=f"{path} (stored config)")
    if cfg.model.roi_head is None:
        diff = "model.roi_head" if stored.model.roi_head is not None else first_stage_difference(cfg, stored)
        what = "this model"
    else:
        if stored.model.roi_head is not None:
            raise InputError("train.init_from must be a one-stage checkpoint (the first stage); this one "
                             "already has a RoI head", path)
        diff, what = first_stage_difference(cfg, stored), "the declared first stage"
    if diff is not None:
        raise InputError(f"train.init_from: the checkpoint's config differs from {what} at '{diff}'", path)
    return ckpt


def load_initial_weights(model: nn.Module, config: Mapping[str, Any], path: PathLike) -> None:
    """Load ``path``'s weights into ``model`` (built from the plain-dict ``config``), as the module doc says."""
    from cornerpoint3d.engine.inference import weights_mismatch

    ckpt = check_initial_config(config, path)
    two_stage = hasattr(model, "first_stage")
    target, what = (model.first_stage, "the declared first stage") if two_stage else (model, "this model")
    problem = weights_mismatch(target, ckpt["model"])
    if problem:
        raise InputError(f"train.init_from: the checkpoint's weights do not fit {what}: {problem}", path)
    target.load_state_dict(ckpt["model"])


def require_first_stage(config: Mapping[str, Any]) -> None:
    """A two-stage config without ``train.init_from`` is refused (its first stage is trained before)."""
    model = config.get("model", {}) if isinstance(config, Mapping) else {}
    train = config.get("train", {}) if isinstance(config, Mapping) else {}
    if isinstance(model, Mapping) and model.get("roi_head") and not (isinstance(train, Mapping)
                                                                      and train.get("init_from")):
        raise InputError("a two-stage config trains its RoI head on a frozen, trained first stage: give "
                         "train --init FIRST_STAGE.pt (or train.init_from)")
