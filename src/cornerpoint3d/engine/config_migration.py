"""Configs of older schemas -> today's schema (stored checkpoints, user YAML, ``--set`` keys).

A checkpoint stores its run's resolved config as a plain dict (``engine.config``), so a
checkpoint trained before a schema change holds the old keys. :func:`migrate_config` turns
such a dict into today's form; a dict already in today's schema is returned unchanged. The
key renames alone (:func:`rename_old_keys`, :func:`renamed_key`) also apply to every YAML file
``load_experiment`` reads, one file at a time before the files are merged, and to each
``--set`` override, so a user's file or key in the old spelling still works.

Migrations, oldest first:

1. Head type. Old: ``model.head.anchor: center | nearest_corner``, ``None`` or absent = chosen by
   ``model.name`` (``centerpoint`` -> centre, ``cornerpoint3d`` -> nearest corner). New:
   ``model.head.type: centre_heatmap | corner_heatmap`` and no ``anchor`` key (the word now
   belongs to SECOND's anchor boxes); every other head key is unchanged. Stored configs only: a
   YAML file with ``anchor`` is refused with the new name (``engine.config.load_experiment``).
2. One post-processing section and one spelling (:data:`RENAMED_KEYS`). Old: each head's
   ``score_threshold``, ``nms_iou_threshold``, ``nms_pre_max``, ``nms_post_max`` and EdgeHead's
   ``proposals_train`` / ``proposals_test``; ``post_center_margin``. New: ``postprocess.
   {score_threshold, iou_threshold, pre_max, post_max}`` (``models.config.PostProcessConfig``),
   ``roi_head.proposals`` (the test budget) with ``proposals.train``, ``post_centre_margin``.
   An old key's value replaces the new key's where a config has both (the old key was written
   later: a file in the old spelling over a base in the new one).
"""

from __future__ import annotations

import copy
from typing import Any, Dict, Mapping, Tuple

#: old ``model.name`` -> the heatmap anchor it chose when ``head.anchor`` was unset
OLD_DEFAULT_ANCHOR = {"centerpoint": "center", "cornerpoint3d": "nearest_corner"}
#: old ``model.head.anchor`` -> new ``model.head.type``
HEAD_TYPE_OF_ANCHOR = {"center": "centre_heatmap", "nearest_corner": "corner_heatmap"}

Key = Tuple[str, ...]

#: the post-processing keys of a head, old name -> name inside its ``postprocess`` section
_POSTPROCESS_KEYS = {"score_threshold": "score_threshold", "nms_iou_threshold": "iou_threshold",
                     "nms_pre_max": "pre_max", "nms_post_max": "post_max"}

#: old dotted key -> today's, in the order they are applied (migration 2 of the module doc)
RENAMED_KEYS: Dict[Key, Key] = {
    **{("model", head, old): ("model", head, "postprocess", new)
       for head in ("head", "roi_head") for old, new in _POSTPROCESS_KEYS.items()},
    ("model", "head", "post_center_margin"): ("model", "head", "post_centre_margin"),
    ("model", "roi_head", "proposals_test"): ("model", "roi_head", "proposals"),
    ("model", "roi_head", "proposals_train"): ("model", "roi_head", "proposals", "train"),
}


def _migrate_head_type(model: Dict[str, Any]) -> None:
    head = model.get("head")
    if head is None:
        head = model["head"] = {}
    if not isinstance(head, dict) or "type" in head:
        return
    anchor = head.pop("anchor", None)
    if anchor is None:
        anchor = OLD_DEFAULT_ANCHOR.get(model.get("name", "centerpoint"))
    if anchor in HEAD_TYPE_OF_ANCHOR:
        head["type"] = HEAD_TYPE_OF_ANCHOR[anchor]
    else:  # not an old schema either: leave the bad value for the schema's one-line error
        head["anchor"] = anchor


def _merge_into(target: Dict[str, Any], key: str, value: Any) -> None:
    """``target[key] = value``, merging key by key where both are mappings (``value`` wins)."""
    below = target.get(key)
    if isinstance(value, Mapping) and isinstance(below, dict):
        for k, v in value.items():
            _merge_into(below, k, v)
    else:
        target[key] = copy.deepcopy(value)


def _move(data: Dict[str, Any], old: Key, new: Key) -> None:
    """Move the value at ``old`` (if any) to ``new``, creating the sections on the way."""
    parent: Any = data
    for part in old[:-1]:
        parent = parent.get(part) if isinstance(parent, dict) else None
    if not isinstance(parent, dict) or old[-1] not in parent:
        return
    value = parent.pop(old[-1])
    target = data
    for part in new[:-1]:
        if not isinstance(target.get(part), dict):
            target[part] = {}
        target = target[part]
    _merge_into(target, new[-1], value)


def rename_old_keys(data: Mapping[str, Any]) -> Dict[str, Any]:
    """``data`` (a whole config or one file's part of it) with the keys of :data:`RENAMED_KEYS`
    under today's names (a new dict; ``data`` is not changed)."""
    out = copy.deepcopy(dict(data))
    for old, new in RENAMED_KEYS.items():
        _move(out, old, new)
    return out


def renamed_key(parts: Key) -> Key:
    """Today's name of a dotted key (split into ``parts``), e.g. of a ``--set`` override:
    ``model.head.nms_post_max`` -> ``model.head.postprocess.post_max``; any other key as it is."""
    for old, new in RENAMED_KEYS.items():
        if parts[:len(old)] == old:
            return renamed_key(new + parts[len(old):])
    return parts


def migrate_config(stored: Mapping[str, Any]) -> Dict[str, Any]:
    """A stored experiment config dict in today's schema (a new dict; ``stored`` is not changed)."""
    data = rename_old_keys(stored)
    model = data.get("model")
    if isinstance(model, dict):
        _migrate_head_type(model)
    return data
