"""Shared torch box operations: one concept per module.

- :mod:`.corners`: BEV corners, nearest corner, angle wrapping (the conventions of ``geometry.boxes``);
- :mod:`.iou`: pairwise rotated BEV / 3D IoU (exact, any device) and SECOND's nearest-axis BEV IoU;
- :mod:`.nms`: rotated BEV NMS, fast with thousands of boxes (and the dense reference);
- :mod:`.box_coder`: the residual (SECOND / OpenPCDet) box coder;
- :mod:`.anchors`: per-class anchors at two rotations on the BEV grid;
- :mod:`.assigner`: IoU-based anchor targets (matched / unmatched thresholds, forced best anchors);
- :mod:`.sampler`: foreground / background proposal sampling for a RoI stage;
- :mod:`.postprocess`: the boxes a head keeps (range, score threshold, top-k, NMS; train / test budgets).
"""
