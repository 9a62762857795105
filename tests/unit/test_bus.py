"""Bus: per-subscriber queues (bounded), latest value, counts, taps."""

from __future__ import annotations

from openral_cfg.runtime.bus import QUEUE_DEPTH, Bus


def test_each_subscriber_gets_every_message_in_order() -> None:
    bus = Bus()
    a, b = bus.subscribe("/x", "a"), bus.subscribe("/x", "b")
    for i in range(3):
        bus.publish("/x", i)
    assert a.drain() == [0, 1, 2]
    assert a.drain() == []
    assert b.drain() == [0, 1, 2]


def test_queue_is_bounded_and_drops_oldest() -> None:
    bus = Bus()
    sub = bus.subscribe("/x", "a")
    for i in range(QUEUE_DEPTH + 5):
        bus.publish("/x", i)
    assert sub.drain() == list(range(5, QUEUE_DEPTH + 5))


def test_latest_count_and_subscribers() -> None:
    bus = Bus()
    assert bus.latest("/x") is None and bus.count("/x") == 0
    assert not bus.has_subscribers("/x")
    bus.publish("/x", "m1")
    bus.publish("/x", "m2")
    assert bus.latest("/x") == "m2" and bus.count("/x") == 2
    bus.subscribe("/x", "a")
    assert bus.has_subscribers("/x") and not bus.has_subscribers("/y")


def test_taps_see_everything_and_do_not_count_as_subscribers() -> None:
    bus = Bus()
    seen: list[tuple[str, object]] = []
    bus.add_tap(lambda topic, msg: seen.append((topic, msg)))
    bus.publish("/a", 1)
    bus.publish("/b", 2)
    assert seen == [("/a", 1), ("/b", 2)]
    assert not bus.has_subscribers("/a")
