"""File formats, datasets, cross-domain transforms, augmentations and voxelization."""
