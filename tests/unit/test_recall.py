"""recall_object: exact before substring, then confidence, then recency; reasons."""

from __future__ import annotations

from openral_cfg.contracts.messages import DetectedObject, WorldObjects
from openral_cfg.perception.recall import recall_object


def obj(track_id: int, label: str, conf: float = 0.9, last_seen: float = 1.0) -> DetectedObject:
    return DetectedObject(track_id=track_id, label=label, xyz=(1.0, 0.1 * track_id, 0.9),
                          extent=(0.08, 0.08, 0.1), confidence=conf, frame_id="map",
                          observations=3, last_seen=last_seen)


def test_exact_match_wins_over_substring_and_case_is_ignored():
    pool = [obj(1, "coffee_mug", conf=0.99), obj(2, "Mug", conf=0.5)]
    res = recall_object(pool, "mug")
    assert res.found and res.reason == ""
    assert [(m.label, m.match) for m in res.matches] == [("Mug", "exact"),
                                                         ("coffee_mug", "substring")]
    assert res.best is not None and res.best.xyz == (1.0, 0.2, 0.9)


def test_substring_only_when_no_exact_match():
    res = recall_object([obj(1, "coffee_mug"), obj(2, "bowl")], " MUG ")
    assert res.found and [m.match for m in res.matches] == ["substring"]


def test_ties_break_by_confidence_then_recency_then_track_id():
    pool = [obj(1, "can", 0.7, 5.0), obj(2, "can", 0.9, 1.0), obj(3, "can", 0.9, 2.0),
            obj(4, "can", 0.9, 2.0)]
    assert [m.track_id for m in recall_object(pool, "can").matches] == [3, 4, 2, 1]


def test_empty_results_carry_a_reason():
    assert "no objects" in recall_object([], "mug").reason
    miss = recall_object([obj(1, "bowl")], "mug")
    assert not miss.found and miss.matches == () and "bowl" in miss.reason
    assert not recall_object([obj(1, "bowl")], "  ").found
    assert not recall_object(None, "mug").found


def test_accepts_a_world_objects_message():
    msg = WorldObjects(stamp=2.0, objects=(obj(7, "apple"),))
    res = recall_object(msg, "apple")
    assert res.found and res.matches[0].track_id == 7 and res.matches[0].frame_id == "map"
