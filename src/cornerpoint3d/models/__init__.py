"""Detectors assembled from named parts: VFE, sparse 3D backbone, BEV backbone, MSGM, dense heads."""
