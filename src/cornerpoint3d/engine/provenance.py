"""Where a model's training data came from, and a warning when a target comes from elsewhere.

A checkpoint stores ``training_data`` (:func:`training_data_provenance`): the
dataset's domain name and, for a simulated domain, the simulator version of its
``domain.json`` and the vehicle and scenery models it records. Simulated domains
change between simulator versions (label taxonomy, sizes, sensor model), and within
a version a domain file may ask for the box vehicles or the box scenery, so a model
trained on one and tested on a target of another is measured across a gap nobody
asked for: :func:`simulator_mismatch` says so.
"""

from __future__ import annotations

from typing import Any, Dict, Mapping, Optional, Tuple

from cornerpoint3d.data.domain import DomainInfo

#: What ``training_data`` says of a checkpoint written before provenance was recorded
#: (every such checkpoint was trained on simulator version 1).
UNRECORDED = {"domain": None, "simulator_version": None, "root": None}

#: The ``domain.json`` keys of a simulated world's models besides its version, and what they
#: name in a warning; a missing key is the box model (sim/generate.py writes them only otherwise).
WORLD_MODELS: Tuple[Tuple[str, str], ...] = (("vehicle_model", "vehicles"), ("scenery_model", "scenery"))


def simulator_version(domain: Optional[DomainInfo]) -> Optional[int]:
    """The simulator version a ``domain.json`` declares; ``None`` for real data and version-1 sets."""
    if domain is None:
        return None
    version = domain.extra.get("simulator_version")
    return version if isinstance(version, int) and not isinstance(version, bool) else None


def world_models(domain: Optional[DomainInfo]) -> Dict[str, Optional[str]]:
    """``{key: model}`` of :data:`WORLD_MODELS` for a simulated domain (``boxes`` where the
    ``domain.json`` names none); ``None`` each for real data."""
    simulated = simulator_version(domain) is not None
    return {key: str(domain.extra.get(key, "boxes")) if simulated else None for key, _ in WORLD_MODELS}


def training_data_provenance(domain: Optional[DomainInfo], root: str, kind: Optional[str] = None) -> Dict[str, Any]:
    """The ``training_data`` entry of a checkpoint (plain data): the ``domain.json``'s name, else
    ``kind`` (``data.domain``, e.g. ``kitti`` for a real KITTI folder), its simulator version and
    its :func:`world_models`."""
    return {"domain": domain.name if domain is not None else kind,
            "simulator_version": simulator_version(domain), "root": str(root), **world_models(domain)}


def simulator_mismatch(training_data: Optional[Mapping[str, Any]], target: Optional[DomainInfo]) -> Optional[str]:
    """A one-line warning when the target's simulator version differs from the training data's,
    or, at the same version, one of its :data:`WORLD_MODELS` does; else ``None``.

    Real targets (no ``domain.json`` or no simulator version in it) never warn, and
    neither do models trained on real data evaluated on real data. A checkpoint that does
    not record the world's models (written before they were recorded) is compared by version.
    """
    target_version = simulator_version(target)
    if target_version is None:
        return None
    trained = dict(training_data or UNRECORDED)
    trained_version = trained.get("simulator_version")
    if trained_version == target_version:
        target_models = world_models(target)
        differ = [f"{name} {trained[key]} against {target_models[key]}" for key, name in WORLD_MODELS
                  if trained.get(key) is not None and trained[key] != target_models[key]]
        if not differ:
            return None
        return (f"the model was trained on simulator version {trained_version} ({trained.get('domain')}) and the "
                f"target {target.name!r} too, but with other models of the world ({', '.join(differ)}): the numbers "
                "include that gap; generate the target with the training data's sections to compare like with like")
    if trained_version is None:
        source = (f"data of domain {trained['domain']!r} without a simulator version"
                  if trained.get("domain") else "data whose simulator version was not recorded (before version 2)")
    else:
        source = f"simulator version {trained_version} ({trained.get('domain')})"
    return (f"the model was trained on {source}, the target {target.name!r} comes from simulator version "
            f"{target_version}: the numbers include that gap; retrain or regenerate to compare like with like")
