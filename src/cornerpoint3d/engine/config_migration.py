"""Stored configs of older schemas -> today's schema (applied where a checkpoint's config is read).

A checkpoint stores its run's resolved config as a plain dict (``engine.config``), so a
checkpoint trained before a schema change holds the old keys. :func:`migrate_config` turns
such a dict into today's form; a dict already in today's schema is returned unchanged.

Migrations, oldest first:

1. Head type (issue 9). Old: ``model.head.anchor: center | nearest_corner``, ``None`` or
   absent = chosen by ``model.name`` (``centerpoint`` -> centre, ``cornerpoint3d`` -> nearest
   corner). New: ``model.head.type: centre_heatmap | corner_heatmap`` and no ``anchor`` key
   (the word now belongs to SECOND's anchor boxes); every other head key is unchanged.
"""

from __future__ import annotations

import copy
from typing import Any, Dict, Mapping

#: old ``model.name`` -> the heatmap anchor it chose when ``head.anchor`` was unset
OLD_DEFAULT_ANCHOR = {"centerpoint": "center", "cornerpoint3d": "nearest_corner"}
#: old ``model.head.anchor`` -> new ``model.head.type``
HEAD_TYPE_OF_ANCHOR = {"center": "centre_heatmap", "nearest_corner": "corner_heatmap"}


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


def migrate_config(stored: Mapping[str, Any]) -> Dict[str, Any]:
    """A stored experiment config dict in today's schema (a new dict; ``stored`` is not changed)."""
    data = copy.deepcopy(dict(stored))
    model = data.get("model")
    if isinstance(model, dict):
        _migrate_head_type(model)
    return data
