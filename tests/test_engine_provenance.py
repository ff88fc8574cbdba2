"""Training-data provenance in checkpoints and the simulator-version warning of ``test``."""

from cornerpoint3d.data.domain import DomainInfo
from cornerpoint3d.engine.provenance import simulator_mismatch, simulator_version, training_data_provenance
from cornerpoint3d.sim.config import load_domain
from cornerpoint3d.sim.generate import SIMULATOR_VERSION, domain_json


def _domain(name: str, version=SIMULATOR_VERSION) -> DomainInfo:
    obj = domain_json(load_domain(name), seed=0, frames=10, val_fraction=0.2)
    if version is None:
        obj.pop("simulator_version")
    else:
        obj["simulator_version"] = version
    return DomainInfo.from_dict(obj)


def test_provenance_records_domain_and_simulator_version():
    rec = training_data_provenance(_domain("waymo"), "data/sim/waymo")
    assert rec == {"domain": "waymo", "simulator_version": SIMULATOR_VERSION, "root": "data/sim/waymo"}
    assert training_data_provenance(None, "kitti")["simulator_version"] is None  # real data
    assert simulator_version(_domain("kitti", version=None)) is None  # a version-1 set has none


def test_same_version_is_quiet_and_real_targets_never_warn():
    trained = training_data_provenance(_domain("waymo"), "w")
    assert simulator_mismatch(trained, _domain("kitti")) is None
    assert simulator_mismatch(trained, None) is None
    assert simulator_mismatch(None, None) is None


def test_other_or_unrecorded_version_warns_naming_both():
    old = training_data_provenance(_domain("waymo", version=1), "w")
    msg = simulator_mismatch(old, _domain("kitti"))
    assert msg and "simulator version 1 (waymo)" in msg and f"version {SIMULATOR_VERSION}" in msg
    msg = simulator_mismatch(None, _domain("kitti"))  # a checkpoint from before provenance existed
    assert msg and "not recorded" in msg and "'kitti'" in msg
