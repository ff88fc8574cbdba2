"""A target's prepared frames shared by the tests that one process runs one after the other.

What a test feeds its model does not depend on the model's weights: the target's frames, read
and integrated (FOV crop, z-shift, ego filter; docs/data.md), voxelized, with their
labels. Two tests whose integration, voxelizer settings and classes are the same read the
very same samples, so a process that runs many tests of one target (``study run --jobs N``,
docs/studies.md) prepares each frame once and hands the next test the kept samples.

Only the samples of the latest key are kept (the study orders a worker's tests so that the
tests of one target and config come together); the batches collated from them are new arrays
every time (:func:`cornerpoint3d.engine.collate.collate_voxel_samples`), so a test cannot
change what the next one reads.
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any, List, Optional, Tuple

from cornerpoint3d.data.integration import DataIntegration
from cornerpoint3d.engine.samples import FrameSamples, VoxelizedSample


class KeptSamples:
    """``samples`` with each item computed once and kept (``len``, ``[]`` and ``dataset`` as
    :class:`~cornerpoint3d.engine.samples.FrameSamples`)."""

    def __init__(self, samples: FrameSamples):
        self.samples = samples
        self.dataset = samples.dataset
        self._items: List[Optional[VoxelizedSample]] = [None] * len(samples)

    def __len__(self) -> int:
        return len(self._items)

    def __getitem__(self, index: int) -> VoxelizedSample:
        item = self._items[index]
        if item is None:
            item = self._items[index] = self.samples[index]
        return item


def inputs_key(source: Tuple[Any, ...], integration: DataIntegration, samples: FrameSamples) -> str:
    """What the samples depend on: the frames read (``source``: root, split, preset, limit,
    values per point), the integration, the voxelizer's settings and the model's classes."""
    return json.dumps({"source": list(source), "integration": dataclasses.asdict(integration),
                       "voxelizer": dataclasses.asdict(samples.voxelizer), "classes": samples.class_names,
                       "keep": samples.keep_sample, "seed": samples.seed}, sort_keys=True, default=str)


class TargetInputs:
    """The prepared samples of the latest target a process tested (see the module doc)."""

    def __init__(self) -> None:
        self._key: Optional[str] = None
        self._kept: Optional[KeptSamples] = None
        self.reused = 0  # tests served from kept samples (for logs and tests)

    def shared(self, source: Tuple[Any, ...], integration: DataIntegration, samples: FrameSamples) -> KeptSamples:
        """The kept samples equal to ``samples`` (those of an earlier test with the same key), else ``samples``
        wrapped to be kept from now on."""
        key = inputs_key(source, integration, samples)
        if key == self._key and self._kept is not None and len(self._kept) == len(samples):
            self.reused += 1
            return self._kept
        self._key, self._kept = key, KeptSamples(samples)
        return self._kept
