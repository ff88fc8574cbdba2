"""Config -> data integration, transform pipelines and frame samples (for training and testing).

The integration settings of a dataset come from, in this order: the config's
explicit ``data.integration`` values, the dataset's ``domain.json`` (simulated
or converted data), the real-data preset named by ``domain`` (kitti, nuscenes,
waymo: ST3D's z-shifts 1.6 / 1.8 / 0 and KITTI's front-view labels).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Optional, Sequence, Tuple

from cornerpoint3d.data.dataset import KittiLayoutDataset
from cornerpoint3d.data.domain import DomainInfo
from cornerpoint3d.data.integration import STANDARD_CLASS_MAP, DataIntegration
from cornerpoint3d.data.pipeline import Pipeline, evaluation_pipeline, training_pipeline
from cornerpoint3d.data.sample import FrameSample
from cornerpoint3d.engine.samples import FrameSamples, Voxelizer
from cornerpoint3d.engine.sections import DataConfig
from cornerpoint3d.errors import InputError
from cornerpoint3d.models.config import GridConfig


def resolve_integration(data: DataConfig, grid: GridConfig, domain: Optional[DomainInfo],
                        preset: Optional[str], root: str) -> DataIntegration:
    """The :class:`DataIntegration` of one dataset under an experiment's data settings.

    Args:
        data: the experiment's data section (class names, features, explicit overrides).
        grid: the experiment's grid (its point range is the integration's range).
        domain: the dataset's ``domain.json``, if it has one.
        preset: a real-data preset name (``kitti``, ``nuscenes``, ``waymo``) for data without one.
        root: the dataset root, for error messages.
    """
    common = dict(point_range=tuple(grid.point_range), class_names=list(data.class_names),
                  point_features=data.point_features,
                  class_map={**STANDARD_CLASS_MAP, **data.integration.class_map},
                  min_points_in_box=data.integration.min_points_in_box)
    if data.integration.ego_radius is not None:
        common["ego_radius"] = data.integration.ego_radius
    explicit = {k: v for k, v in (("z_shift", data.integration.z_shift), ("fov_only", data.integration.fov_only))
                if v is not None}
    try:
        if domain is not None:
            return DataIntegration.for_domain(domain, **common, **explicit)
        if preset is not None:
            return DataIntegration.for_dataset(preset, **common, **explicit)
        if len(explicit) == 2:
            return DataIntegration(**common, **explicit)
    except ValueError as e:
        raise InputError(f"data integration settings: {e}", root) from None
    raise InputError("the dataset has no domain.json: name its kind (data.domain / --domain kitti, "
                     "nuscenes or waymo) or set data.integration.z_shift and fov_only", root)


def voxelizer_for(data: DataConfig, grid: GridConfig, training: bool) -> Voxelizer:
    return Voxelizer(voxel_size=tuple(grid.voxel_size), point_range=tuple(grid.point_range),
                     max_points_per_voxel=data.max_points_per_voxel,
                     max_voxels=data.max_voxels_train if training else data.max_voxels_test,
                     num_features=data.point_features)


def open_dataset(root: str, split: Optional[str], limit: Optional[int] = None,
                 frames: Optional[Sequence[str]] = None, point_features: Optional[int] = None,
                 preset: Optional[str] = None) -> KittiLayoutDataset:
    """The frames of ``split`` (or the explicit ``frames``), the first ``limit`` of them if given.

    ``point_features`` (values per point of the ``.bin`` files) defaults to ``domain.json``'s,
    else the ``preset``'s (:class:`KittiLayoutDataset`)."""
    dataset = KittiLayoutDataset(root, split, frames=frames, point_features=point_features, preset=preset)
    if len(dataset) == 0:
        raise InputError(f"split '{split}' has no frames", root)
    if limit is not None:
        if limit < 1:
            raise InputError(f"--limit must be >= 1, got {limit}")
        dataset = KittiLayoutDataset(root, split, frames=dataset.frame_ids[:limit], point_features=point_features,
                                     preset=preset)
    return dataset


def open_source(data: DataConfig) -> Tuple[Sequence[FrameSample], Optional[DomainInfo]]:
    """The source frames of ``data`` in its ``format``, and their ``domain.json`` if any."""
    if data.format == "kitti_layout":
        dataset = open_dataset(data.root, data.split, preset=data.domain)
        return dataset, dataset.domain
    if data.format == "waymo_processed":
        from cornerpoint3d.data.formats.waymo import WaymoProcessedDataset

        return WaymoProcessedDataset(data.root, data.info_file, data.sampled_interval), None
    from cornerpoint3d.data.formats.nuscenes import NuScenesDataset, require_devkit

    require_devkit()
    from nuscenes import NuScenes
    from nuscenes.utils.splits import create_splits_scenes

    nusc = NuScenes(version=data.nuscenes_version, dataroot=data.root, verbose=False)
    scenes = create_splits_scenes().get(data.split)
    if scenes is None:
        raise InputError(f"'{data.split}' is not a nuScenes scene split", data.root)
    wanted = set(scenes)
    tokens = [s["token"] for s in nusc.sample if nusc.get("scene", s["scene_token"])["name"] in wanted]
    return NuScenesDataset(nusc, tokens[::data.sampled_interval]), None


def check_source(data: DataConfig, grid: GridConfig) -> None:
    """Raise the :class:`InputError` :func:`training_samples` would, for a KITTI-layout source, without
    reading a frame: a launcher checks once before it starts its processes (each would say it)."""
    if data.format != "kitti_layout":
        return
    _, domain = open_source(data)
    resolve_integration(data, grid, domain, data.domain, data.root)


def training_samples(data: DataConfig, grid: GridConfig, seed: int) -> FrameSamples:
    """The source training frames: integration + augmentation + voxelization."""
    dataset, domain = open_source(data)
    if len(dataset) == 0:
        raise InputError(f"the source split '{data.split}' has no frames", data.root)
    integration = resolve_integration(data, grid, domain, data.domain, data.root)
    pipeline: Pipeline = training_pipeline(integration, data.augmentation)
    return FrameSamples(dataset, pipeline, voxelizer_for(data, grid, True), data.class_names, seed)


def target_integration(data: DataConfig, grid: GridConfig, domain: Optional[DomainInfo], preset: Optional[str],
                       root: str, **overrides) -> DataIntegration:
    """The integration of a *target* dataset (``test``, ``predict``, ``viz``).

    The target's own z-shift, FOV rule and ego filter apply, never the source's
    explicit overrides; ``overrides`` (``z_shift``, ``fov_only``, ``ego_radius``
    from the command line; ``None`` = not given) win over the target's defaults.
    """
    given = {k: v for k, v in overrides.items() if v is not None}
    section = replace(data.integration, z_shift=None, fov_only=None, ego_radius=None, min_points_in_box=0)
    target = replace(data, integration=replace(section, **given))
    return resolve_integration(target, grid, domain, preset, root)


def evaluation_samples(data: DataConfig, grid: GridConfig, root: str, split: Optional[str],
                       preset: Optional[str], limit: Optional[int] = None,
                       frames: Optional[Sequence[str]] = None, ego_radius: Optional[float] = None,
                       point_features: Optional[int] = None) -> tuple[FrameSamples, DataIntegration]:
    """Target frames for testing: the target's integration, no augmentation; frames kept for output.

    ``point_features``: values per point of the target's ``.bin`` files (default: its ``domain.json``'s,
    else the ``preset``'s)."""
    dataset = open_dataset(root, split, limit, frames, point_features, preset)
    integration = target_integration(data, grid, dataset.domain, preset, root, ego_radius=ego_radius)
    samples = FrameSamples(dataset, evaluation_pipeline(integration), voxelizer_for(data, grid, False),
                           data.class_names, seed=0, keep_sample=True)
    return samples, integration
