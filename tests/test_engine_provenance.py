"""Training-data provenance in checkpoints and the simulator-version warning of ``test``."""

from cornerpoint3d.data.domain import DomainInfo
from cornerpoint3d.engine.provenance import (initial_weights_mismatch, simulator_mismatch, simulator_version,
                                             training_data_provenance)
from cornerpoint3d.sim.config import VehicleConfig, load_domain, replace
from cornerpoint3d.sim.config_scenery import SceneryConfig
from cornerpoint3d.sim.generate import SIMULATOR_VERSION, domain_json


#: the box vehicles and the box scenery, whatever a preset casts
BOXES = {"vehicles": VehicleConfig(model="boxes"), "scenery": SceneryConfig()}


def _domain(name: str, version=SIMULATOR_VERSION, **sections) -> DomainInfo:
    obj = domain_json(replace(load_domain(name), **sections), seed=0, frames=10, val_fraction=0.2)
    if version is None:
        obj.pop("simulator_version")
    else:
        obj["simulator_version"] = version
    return DomainInfo.from_dict(obj)


def test_provenance_records_domain_and_simulator_version():
    rec = training_data_provenance(_domain("waymo", **BOXES), "data/sim/waymo")
    assert rec == {"domain": "waymo", "simulator_version": SIMULATOR_VERSION, "root": "data/sim/waymo",
                   "vehicle_model": "boxes", "scenery_model": "boxes"}
    meshes = training_data_provenance(_domain("waymo", **{**BOXES, "vehicles": VehicleConfig(model="meshes")}), "w")
    assert meshes["vehicle_model"] == "meshes" and meshes["scenery_model"] == "boxes"
    real = training_data_provenance(None, "kitti")
    assert real["simulator_version"] is None and real["vehicle_model"] is None  # real data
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


def test_other_models_of_the_world_at_the_same_version_warn_naming_them():
    meshes = _domain("waymo", vehicles=VehicleConfig(model="meshes"), scenery=SceneryConfig(model="detailed"))
    trained = training_data_provenance(meshes, "w")
    assert simulator_mismatch(trained, _domain("kitti", vehicles=VehicleConfig(model="meshes"),
                                                scenery=SceneryConfig(model="detailed"))) is None
    msg = simulator_mismatch(trained, _domain("kitti", **BOXES))
    assert msg and "vehicles meshes against boxes" in msg and "scenery detailed against boxes" in msg
    assert "'kitti'" in msg and "\n" not in msg
    msg = simulator_mismatch(trained, _domain("kitti", **{**BOXES, "scenery": SceneryConfig(model="detailed")}))
    assert "vehicles meshes against boxes" in msg and "scenery detailed against" not in msg
    # a checkpoint written before the models were recorded is compared by its version alone
    older = {k: v for k, v in trained.items() if k not in ("vehicle_model", "scenery_model")}
    assert simulator_mismatch(older, _domain("kitti", **BOXES)) is None


def test_initial_weights_from_another_world_warn():
    meshes = {"vehicles": VehicleConfig(model="meshes"), "scenery": SceneryConfig(model="detailed")}
    here = training_data_provenance(_domain("waymo", **meshes), "w")
    assert initial_weights_mismatch(here, here, two_stage=True) is None
    msg = initial_weights_mismatch(training_data_provenance(_domain("waymo", version=1, **meshes), "w"), here, True)
    assert msg and f"simulator version 1 against {SIMULATOR_VERSION}" in msg and "frozen first stage" in msg
    msg = initial_weights_mismatch(training_data_provenance(_domain("waymo", **BOXES), "w"), here, False)
    assert msg and "vehicles boxes against meshes" in msg and "scenery boxes against detailed" in msg
    # a first stage of another domain under a RoI head trained here; fine-tuning on it is deliberate
    kitti = training_data_provenance(_domain("kitti", **meshes), "k")
    assert "domain 'kitti' against 'waymo'" in initial_weights_mismatch(kitti, here, two_stage=True)
    assert initial_weights_mismatch(kitti, here, two_stage=False) is None
    # real data on either side, and unrecorded weights, never warn
    real = training_data_provenance(None, "kitti_real", "kitti")
    assert initial_weights_mismatch(real, here, False) is None and initial_weights_mismatch(here, real, False) is None
    assert initial_weights_mismatch(None, here, True) is None
