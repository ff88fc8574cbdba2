"""``checkpoints/MANIFEST.json``: what each shipped checkpoint is, matched to a study's runs.

For every release checkpoint in the folder whose weights hash is a run of the spec
(:func:`cornerpoint3d.study.runner.shipped_run_ids`): its file, size and SHA-256, the run,
model, source domain, augmentation and first stage, the simulator version and iterations it
was trained with, the training time its release note records, how it stores its weights
(``engine.release_storage``), and, when the study folder
holds the run's test on its own source domain, the within-domain val APs with their 95 %
bootstrap intervals (the spec's ``bootstrap`` draws over the val frames when that test did not
compute them). For a file the folder's previous manifest already described (same SHA-256),
that entry's APs are kept, so that a manifest rewritten from a study folder without those
tests, or with tests run without intervals, loses nothing. ``tests/test_study.py`` checks
the shipped manifest against the files.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any, Dict, Optional

from cornerpoint3d.errors import InputError
from cornerpoint3d.study.runner import plan, shipped_run_ids, test_folder
from cornerpoint3d.study.spec import METRICS, StudySpec

MANIFEST_FILE = "MANIFEST.json"


def file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def _bootstrapped(folder: Path, metrics: Dict[str, Any], level: str, replicates: int) -> Dict[str, Any]:
    """``{metric: {"R40": {level: {low, high}}}}``: the 95 % bootstrap intervals over frames of a
    test output that was run without them, from its predictions and ground truth."""
    from cornerpoint3d.metrics.bootstrap import bootstrap_ap
    from cornerpoint3d.metrics.config import EvalConfig
    from cornerpoint3d.metrics.loading import load_frameset

    config = EvalConfig(protocol=metrics["protocol"], classes=("Car",), metrics=tuple(METRICS),
                        cs_definition=metrics.get("cs_definition", "paper"), alpha=metrics.get("alpha", 1.0))
    got = bootstrap_ap(load_frameset(folder / "ground_truth", folder / "predictions"), config, replicates,
                       levels=[level])["Car"]
    return {m: {"R40": {level: {"low": got[m]["R40"][level].low, "high": got[m]["R40"][level].high}}}
            for m in METRICS}


def _has_intervals(within: Optional[Dict[str, Any]]) -> bool:
    """Whether a manifest entry's within-domain APs all carry their interval."""
    return within is not None and all("low" in within.get(m, {}) for m in METRICS)


def _within_domain(folder: Path, replicates: int) -> Optional[Dict[str, Any]]:
    """The val APs of a study test output (its metrics.json), at Moderate or overall, R40, with
    their bootstrap intervals (``replicates`` draws when the test did not compute them)."""
    metrics_file = folder / "metrics.json"
    if not metrics_file.is_file():
        return None
    metrics = json.loads(metrics_file.read_text())
    level = "moderate" if metrics["protocol"] == "kitti" else "overall"
    aps = metrics["results"]["Car"]
    intervals = metrics.get("bootstrap", {}).get("intervals", {}).get("Car", {})
    if not intervals and replicates > 0 and (folder / "predictions").is_dir():
        intervals = _bootstrapped(folder, metrics, level, replicates)
    out: Dict[str, Any] = {"protocol": metrics["protocol"], "level": level, "frames": metrics["num_frames"]}
    for m in METRICS:
        cell: Dict[str, Any] = {"value": round(aps[m]["R40"][level], 2)}
        iv = intervals.get(m, {}).get("R40", {}).get(level)
        if iv:
            cell.update(low=round(iv["low"], 2), high=round(iv["high"], 2))
        out[m] = cell
    return out


def _known_within_domain(path: Path) -> Dict[str, Dict[str, Any]]:
    """SHA-256 -> within-domain val APs, from an existing manifest (empty without one)."""
    if not path.is_file():
        return {}
    try:
        entries = json.loads(path.read_text())["checkpoints"]
        return {e["sha256"]: e["within_domain_val"] for e in entries if e.get("within_domain_val")}
    except (ValueError, KeyError, TypeError) as err:
        raise InputError(f"not a checkpoint manifest ({err})", path) from None


def build_manifest(spec: StudySpec, study_dir: Optional[Path], checkpoints: Path) -> Dict[str, Any]:
    """The manifest of ``checkpoints`` (module doc); ``study_dir``: where the within-domain tests are."""
    from cornerpoint3d.engine.checkpoint import load_checkpoint

    planned = plan(spec, study_dir or Path("."), checkpoints)
    known = _known_within_domain(Path(checkpoints) / MANIFEST_FILE)
    by_hash = shipped_run_ids(checkpoints)
    file_of_hash = {h: Path(p).name for h, p in by_hash.items()}
    entries = []
    for name, run in planned.items():
        if run.shipped is None or any(e["file"] == run.shipped.name for e in entries):
            continue
        ckpt = load_checkpoint(run.shipped)
        config = ckpt["config"]
        first = planned[run.spec.first_stage].weights_hash if run.spec.first_stage else None
        # what the manifest said of the same file stands (the same weights on the same source
        # give the same APs, and an earlier test may have recorded intervals); else the study's test
        digest = file_sha256(run.shipped)
        within = known.get(digest)
        if study_dir is not None and not _has_intervals(within):
            within = _within_domain(test_folder(study_dir, run, run.spec.source), spec.bootstrap) or within
        release = ckpt.get("release") or {}
        entries.append({
            "file": run.shipped.name, "bytes": run.shipped.stat().st_size, "sha256": digest,
            "run": name, "model": config["model"]["name"], "source": run.spec.source,
            "augmentation": run.spec.augmentation, "first_stage": file_of_hash.get(first) if first else None,
            "weights_hash": run.weights_hash,
            "simulator_version": (ckpt.get("training_data") or {}).get("simulator_version"),
            "iterations": ckpt.get("iteration"), "training_seconds": release.get("training_seconds"),
            "storage": release.get("storage", "float32"),
            "within_domain_val": within,
        })
    total = sum(e["bytes"] for e in entries)
    return {"spec": spec.path, "checkpoints": entries, "total_bytes": total}


def write_manifest(spec: StudySpec, study_dir: Optional[Path], checkpoints: Path) -> Path:
    from cornerpoint3d.io_utils import atomic_write_json

    path = Path(checkpoints) / MANIFEST_FILE
    atomic_write_json(path, build_manifest(spec, study_dir, Path(checkpoints)))
    return path
