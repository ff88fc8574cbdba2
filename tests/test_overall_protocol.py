"""The overall protocol (pseudo-camera targets): no difficulty filter, distance bands."""

import numpy as np
import pytest

from cornerpoint3d.metrics.config import EvalConfig
from cornerpoint3d.metrics.evaluate import evaluate_frames
from cornerpoint3d.metrics.synthetic import ground_truth_as_detections, random_set

from test_kitti_protocol import REPEAT, ev, obj


def overall(gts, dets, **kw):
    kw.setdefault("protocol", "overall")
    return ev(gts, dets, **kw)


def test_levels_and_no_difficulty_filter():
    # heavily occluded, truncated, tiny 2D box: all still valid in the overall protocol
    gt = [obj("Car", 0, 20, occ=3, trunc=0.9, bbox=(0, 0, 1, 1))]
    det = [obj("Car", 0, 20, score=0.9, bbox=(0, 0, 1, 1))]
    r = overall([gt], [det])
    assert r.levels == ["overall", "0-30m", "30-50m", "50m+"]
    assert r.num_gt["Car"] == {"overall": REPEAT, "0-30m": REPEAT, "30-50m": 0, "50m+": 0}
    assert r.ap["Car"]["bev"]["R40"]["overall"] == pytest.approx(100.0)
    assert r.ap["Car"]["bev"]["R40"]["0-30m"] == pytest.approx(100.0)
    assert r.ap["Car"]["bev"]["R40"]["30-50m"] == 0.0
    js = r.to_json()
    assert set(js["results"]["Car"]["bev"]["R40"]) == {"overall", "0-30m", "30-50m", "50m+"}
    assert js["protocol"] == "overall"


def test_band_membership_of_gt_and_detections():
    # GT at 29.9 m (band 0-30), its detection at 30.1 m (band 30-50)
    gt = [obj("Car", 0, 29.9)]
    det = [obj("Car", 0, 30.1, score=0.9)]
    r = overall([gt], [det])
    # 0-30m: the GT is valid but the detection is outside the band -> FN only
    assert r.ap["Car"]["bev"]["R40"]["0-30m"] == 0.0
    assert r.num_gt["Car"]["0-30m"] == REPEAT
    # 30-50m: no valid GT; the detection matches the (ignored) out-of-band GT -> consumed, not FP
    assert r.num_gt["Car"]["30-50m"] == 0
    # overall: a TP
    assert r.ap["Car"]["bev"]["R40"]["overall"] == pytest.approx(100.0)
    # an unmatched detection in band 30-50 is an FP there but not in 0-30
    gt2 = [obj("Car", 0, 20), obj("Car", 0, 40)]
    det2 = [obj("Car", 0, 20, score=0.5), obj("Car", 0, 40, score=0.6), obj("Car", 10, 45, score=0.9)]
    r = overall([gt2], [det2])
    assert r.ap["Car"]["bev"]["R40"]["0-30m"] == pytest.approx(100.0)
    assert r.ap["Car"]["bev"]["R40"]["30-50m"] == pytest.approx(50.0)
    # range is the BEV distance sqrt(x^2 + z^2): x = 40, z = 10 lies in 30-50
    r = overall([[obj("Car", 40, 10)]], [[obj("Car", 40, 10, score=0.9)]])
    assert r.num_gt["Car"]["30-50m"] == REPEAT and r.num_gt["Car"]["0-30m"] == 0


def test_gt_fed_back_gives_100_and_van_stays_neighbour():
    gts, _ = random_set(400, seed=11)
    dets = ground_truth_as_detections(gts)

    res = evaluate_frames(gts, dets, EvalConfig(protocol="overall", classes=("Car",)))
    for m in ("bev", "3d", "cs_bev", "cs_abs"):
        for lv in ("overall", "0-30m", "30-50m", "50m+"):
            assert res.num_gt["Car"][lv] >= 41
            assert res.ap["Car"][m]["R40"][lv] == pytest.approx(100.0), (m, lv)
    # a Van detection on a Van GT is not considered; a Car detection on a Van GT is consumed
    r = overall([[obj("Car", 0, 20), obj("Van", 5, 30)]], [[obj("Car", 0, 20, score=0.5),
                                                            obj("Car", 5, 30, score=0.9)]])
    assert r.ap["Car"]["bev"]["R40"]["overall"] == pytest.approx(100.0)


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from(["kitti", "overall"]), st.sampled_from(["paper", "released"]))
def test_property_frame_order_does_not_matter(seed, protocol, definition):
    gts, dets = random_set(25, seed=seed)
    perm = np.random.default_rng(seed).permutation(25)
    cfg = EvalConfig(protocol=protocol, cs_definition=definition)
    a = evaluate_frames(gts, dets, cfg).to_json()["results"]
    b = evaluate_frames([gts[i] for i in perm], [dets[i] for i in perm], cfg).to_json()["results"]
    assert a == b
