"""A study spec's ``resources``: the SLURM resources of its jobs (``study run --executor slurm``).

At the top of the spec, for every run, and in a run, for that run's jobs only, one mapping per
kind of job, ``train`` (a run's training) and ``test`` (each test of the run)::

    resources:
      train: {gpus: 1, cpus: 8, mem_gb: 32, time_min: 240, partition: gpu}
      test: {cpus: 4, time_min: 30}

A run's value of a key wins over the top's, a ``--slurm-*`` flag over both
(docs/studies.md "On a cluster"). Only ``study run --executor slurm`` reads them: they change
no run's identity, checkpoint or result.
"""

from __future__ import annotations

from typing import Any, Dict, Mapping, Tuple

#: the kinds of job a ``resources`` mapping sets
KINDS = ("train", "test")
#: key -> (type, least value; ``None``: a non-empty text)
KEYS: Mapping[str, Tuple[type, Any]] = {"partition": (str, None), "time_min": (int, 1), "cpus": (int, 1),
                                        "gpus": (int, 0), "mem_gb": (int, 1)}

#: kind -> key -> value, as the spec gives them
Resources = Dict[str, Dict[str, Any]]


def read_resources(reader: Any, key: str = "resources") -> Resources:
    """``reader``'s ``resources`` mapping (``{}`` where it has none), checked: kinds from
    :data:`KINDS`, keys from :data:`KEYS`, each of its type and at least its least value.

    ``reader``: the spec's reader of the mapping holding ``key`` (``study.spec._Reader``).

    Raises:
        InputError: one line naming the spec and the key (``runs.NAME.resources.train.gpus``).
    """
    top = type(reader)(reader.path, reader.mapping(key, {}), f"{reader.where}{key}.")
    top.check_keys(KINDS)
    out: Resources = {}
    for kind in top.data:
        r = type(reader)(reader.path, top.mapping(kind), f"{top.where}{kind}.")
        r.check_keys(tuple(KEYS))
        values: Dict[str, Any] = {}
        for name, (kind_of, least) in KEYS.items():
            if name not in r.data:
                continue
            value = r.get(name, kind_of)
            if least is None and not value.strip():
                raise r.fail(name, "must not be empty")
            if least is not None and value < least:
                raise r.fail(name, f"must be at least {least}, got {value}")
            values[name] = value
        out[kind] = values
    return out
