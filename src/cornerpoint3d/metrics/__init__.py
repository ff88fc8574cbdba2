"""Closer-surface similarities, the KITTI and overall AP protocols, reports and G_cs analysis.

Pure numpy/numba over plain data: nothing here imports torch.

Modules (one concept each):

- ``config``: :class:`EvalConfig` (protocol, classes, metrics, G_cs definition,
  alpha, match thresholds, the released code's CS gate).
- ``frameset``: a whole set as flat arrays (:class:`FrameSet`, :class:`FlatObjects`).
- ``loading``: label/result directories and split files -> frames (strict, batched).
- ``similarity``: per-pair BEV IoU, 3D IoU, DontCare overlaps and G_cs (numba).
- ``protocols``: which GT/detections count: KITTI difficulties, the overall protocol
  and its range bands.
- ``matching``: the devkit's greedy matching, score thresholds and 41-point precision
  (numba), R11 / R40.
- ``evaluate``: the typed API, ``evaluate_frames`` (in memory) and ``evaluate_kitti``
  (directories) -> :class:`EvalResult` (``to_json()``).
- ``report``: text table and Markdown.
- ``gcs_analysis``: G_cs of matched pairs and the paper's proportion difference.
- ``synthetic``: random KITTI-like frames (labels through a real KITTI calib, simulated
  detections) for tests, the example and benchmarks; ``synthetic_set`` writes them in the
  KITTI layout (``benchmarks/kitti_synth.py`` is its command line).
- ``compare``: two result folders compared by G_cs (what ``cornerpoint3d eval compare`` prints).
- ``greedy_match``: one-to-one matching of detections to labels in score order.
- ``distance_bands``: recall of labelled objects and false positives per frame by distance band
  (``benchmarks/sim_to_real.py``).

Typical use::

    from cornerpoint3d.metrics.config import EvalConfig
    from cornerpoint3d.metrics.evaluate import evaluate_kitti
    result = evaluate_kitti("label_2", "results", EvalConfig(cs_definition="paper"), split="val.txt")
    result.ap["Car"]["cs_abs"]["R40"]["moderate"]
"""
