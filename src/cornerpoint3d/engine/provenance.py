"""Where a model's training data came from, and a warning when a target comes from elsewhere.

A checkpoint stores ``training_data`` (:func:`training_data_provenance`): the
dataset's domain name and, for a simulated domain, the simulator version of its
``domain.json`` and the vehicle and scenery models it records. Simulated domains
change between simulator versions (label taxonomy, sizes, sensor model), and within
a version a domain file may ask for the box vehicles or the box scenery, so a model
trained on one and tested on a target of another is measured across a gap nobody
asked for: :func:`simulator_mismatch` says so. A run started from another run's weights
(``train.init_from``) whose data comes from another simulated world than those weights' gets the
same kind of line (:func:`initial_weights_mismatch`).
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


def initial_weights_mismatch(initial: Optional[Mapping[str, Any]], training: Mapping[str, Any],
                             two_stage: bool) -> Optional[str]:
    """A one-line warning when a run's ``train.init_from`` weights were trained on another simulated
    world than the run's own data, else ``None``.

    Args:
        initial: the ``training_data`` of the checkpoint the run starts from (``None``: not recorded).
        training: the run's own ``training_data`` (:func:`training_data_provenance`).
        two_stage: whether the weights are a frozen first stage under a RoI head trained here; its
            RoI head then also learns from another domain than its first stage did.

    Both simulated: another simulator version, or at the same version another of the
    :data:`WORLD_MODELS`, warns. A two-stage run also warns when the two domains' names differ.
    Real data on either side, and weights that do not record a version, never warn: fine-tuning a
    simulated model on real data is deliberate.
    """
    initial = dict(initial or UNRECORDED)
    before, now = initial.get("simulator_version"), training.get("simulator_version")
    differ = []
    if before is not None and now is not None:
        if before != now:
            differ.append(f"simulator version {before} against {now}")
        else:
            differ += [f"{name} {initial[key]} against {training.get(key)}" for key, name in WORLD_MODELS
                       if initial.get(key) is not None and initial[key] != training.get(key)]
    if two_stage and initial.get("domain") and training.get("domain") and initial["domain"] != training["domain"]:
        differ.insert(0, f"domain {initial['domain']!r} against {training['domain']!r}")
    if not differ:
        return None
    what = ("its RoI head learns on other data than its frozen first stage was trained on" if two_stage
            else "it goes on from weights trained on another world")
    return f"train.init_from: the initial weights and this run's data differ ({', '.join(differ)}): {what}"
