"""Where a model's training data came from, and a warning when a target comes from elsewhere.

A checkpoint stores ``training_data`` (:func:`training_data_provenance`): the
dataset's domain name and, for a simulated domain, the simulator version of its
``domain.json``. Simulated domains change between simulator versions (label
taxonomy, sizes, sensor model), so a model trained on one version and tested on
a target of another is measured across a gap nobody asked for:
:func:`simulator_mismatch` says so.
"""

from __future__ import annotations

from typing import Any, Dict, Mapping, Optional

from cornerpoint3d.data.domain import DomainInfo

#: What ``training_data`` says of a checkpoint written before provenance was recorded
#: (every such checkpoint was trained on simulator version 1).
UNRECORDED = {"domain": None, "simulator_version": None, "root": None}


def simulator_version(domain: Optional[DomainInfo]) -> Optional[int]:
    """The simulator version a ``domain.json`` declares; ``None`` for real data and version-1 sets."""
    if domain is None:
        return None
    version = domain.extra.get("simulator_version")
    return version if isinstance(version, int) and not isinstance(version, bool) else None


def training_data_provenance(domain: Optional[DomainInfo], root: str, kind: Optional[str] = None) -> Dict[str, Any]:
    """The ``training_data`` entry of a checkpoint (plain data): the ``domain.json``'s name, else
    ``kind`` (``data.domain``, e.g. ``kitti`` for a real KITTI folder)."""
    return {"domain": domain.name if domain is not None else kind,
            "simulator_version": simulator_version(domain), "root": str(root)}


def simulator_mismatch(training_data: Optional[Mapping[str, Any]], target: Optional[DomainInfo]) -> Optional[str]:
    """A one-line warning when the target's simulator version differs from the training data's, else ``None``.

    Real targets (no ``domain.json`` or no simulator version in it) never warn, and
    neither do models trained on real data evaluated on real data.
    """
    target_version = simulator_version(target)
    if target_version is None:
        return None
    trained = dict(training_data or UNRECORDED)
    trained_version = trained.get("simulator_version")
    if trained_version == target_version:
        return None
    if trained_version is None:
        source = (f"data of domain {trained['domain']!r} without a simulator version"
                  if trained.get("domain") else "data whose simulator version was not recorded (before version 2)")
    else:
        source = f"simulator version {trained_version} ({trained.get('domain')})"
    return (f"the model was trained on {source}, the target {target.name!r} comes from simulator version "
            f"{target_version}: the numbers include that gap; retrain or regenerate to compare like with like")
