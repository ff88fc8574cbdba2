"""Sparse 3D and 2D BEV backbones, the voxel feature encoder and the to-BEV step."""
