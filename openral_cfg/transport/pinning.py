"""One writer per single-publisher topic, pinned by its identity, checked on every sample.

Every plan topic except ``topics.MULTI_PUBLISHER_TOPICS`` has exactly one publisher (the
compiler's OR409/OR410). On DDS any process on the domain can add a writer to it, so a
reader of such a topic pins the first writer that matched it (its publication handle, and
its GUID for the report) and judges each sample by the writer that wrote it, from the
sample's own SampleInfo. That holds however short-lived the other writer is: a writer
that matches, writes once and is deleted between two pumps still left its sample in the
reader's queue with its own publication handle. (A count of matched writers read at pump
time, the earlier rule, missed exactly that writer.)

A sample from any other writer is dropped, before it is decoded, and the topic is held
from then on: nothing more of it is delivered, the pinned writer's samples included. For
the simulator's command topic that is the fail-closed reaction: it keeps the kernel's
last target and never applies a foreign one (HZ-013). The run reports every foreign
writer (topic, GUID, first seen, samples dropped) and ends with exit 3 and OR547.

At the start of the run (every reader matched, every process ready) the pin is sealed
(``seal``): the one writer matched then; two or more, and the topic is held from tick 0.
So a writer that matched, wrote and left before the start is foreign too.

Residual: a writer matched at the start while the plan's own writer is not yet (a
discovery race an attacker on the domain would have to win) takes the pin; the plan's
writer is then the foreign one, the topic is held from its first sample and the run still
ends with OR547, but what the attacker wrote before that was applied (docs/ros2.md:
DDS Security is what closes this).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class ForeignWriter:
    topic: str
    guid: str  # "" when it left before anyone could ask its GUID
    handle: int  # the publication handle this process saw (local to the process)
    first_seen_t: float  # sim time of the pump that first took one of its samples
    dropped: int = 0

    def as_dict(self) -> dict[str, object]:
        return {"topic": self.topic, "guid": self.guid or f"handle:{self.handle:016x}",
                "first_seen_t": self.first_seen_t, "dropped": self.dropped}


class WriterPins:
    """The pinned writer of each single-publisher topic a process reads, and the rest."""

    def __init__(self) -> None:
        self.pinned: dict[str, int] = {}
        self.held: set[str] = set()  # topics that had a foreign sample: none delivered since
        self.foreign: dict[tuple[str, int], ForeignWriter] = {}

    def seal(self, topic: str, matched_now: list[int], guid_of: object) -> None:
        """Pin ``topic`` at the start of the run, when the plan's own writer has matched:
        exactly one writer matched is the pin (samples still queued from a writer that
        matched and left before are then foreign); more than one, and the topic is held
        from the start, every writer but the first matched recorded as foreign (which of
        them is the plan's cannot be told: nothing of it is applied)."""
        if not matched_now:
            return  # the first sample pins (it cannot come before its writer matched)
        self.pinned[topic] = matched_now[0]
        for handle in matched_now[1:]:
            self.foreign.setdefault((topic, handle), ForeignWriter(
                topic, guid_of(handle), handle, 0.0))  # type: ignore[operator]
            self.held.add(topic)

    def admit(self, topic: str, handle: int, matched_in_order: dict[int, str],
              guid_of: object, t: float) -> bool:
        """Whether a sample of ``topic`` written by ``handle`` may be delivered.

        ``matched_in_order``: the reader's writers in the order they matched (the first
        is the pin); ``guid_of``: the reader's handle -> GUID lookup, for the report."""
        pin = self.pinned.get(topic)
        if pin is None:
            # The first writer that matched; if the match went unrecorded, the writer of
            # the first sample (it matched no later than it delivered).
            pin = next(iter(matched_in_order), handle)
            self.pinned[topic] = pin
        if handle != pin:
            key = (topic, handle)
            fw = self.foreign.get(key)
            if fw is None:
                fw = self.foreign[key] = ForeignWriter(
                    topic, guid_of(handle), handle, t)  # type: ignore[operator]
            fw.dropped += 1
            self.held.add(topic)
            return False
        return topic not in self.held

    def report(self) -> list[dict[str, object]]:
        return [fw.as_dict() for fw in sorted(self.foreign.values(),
                                              key=lambda f: (f.first_seen_t, f.topic, f.guid))]
