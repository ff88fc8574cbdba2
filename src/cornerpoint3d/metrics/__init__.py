"""Closer-surface similarities, the KITTI and overall AP protocols, reports and G_cs analysis.

Pure numpy/numba over plain data: nothing here imports torch.
"""
