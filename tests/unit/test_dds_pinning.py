"""The pinned writer of a single-publisher topic, judged per sample (transport/pinning.py):
a writer that matches, writes once and is deleted before the reader takes anything is
still caught by its sample's publication handle, and named by the GUID it had."""

from __future__ import annotations

import sys
from pathlib import Path

from openral_cfg.transport.dds import DdsTransport, lease_domain_id, loopback_config, wait_until
from openral_cfg.transport.pinning import WriterPins

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fixtures" / "dds"))
from peer import COMMAND, COMMAND_TYPE, command


def test_a_hit_and_run_writer_between_two_takes_is_dropped_by_its_sample_info() -> None:
    lease = lease_domain_id()
    try:
        config = loopback_config()
        sim = DdsTransport(lease.domain_id, config=config)
        # one Domain (its configuration) per process; more participants join it
        kernel = DdsTransport(lease.domain_id)
        attacker = DdsTransport(lease.domain_id)
        reader = sim.subscriber(COMMAND, COMMAND_TYPE, track_writers=True)
        own = kernel.publisher(COMMAND, COMMAND_TYPE)
        assert wait_until(lambda: reader.matched() == 1 and own.matched() == 1, 20)
        pins = WriterPins()
        msg = command(kernel.types.store)
        own.publish(msg)
        # The hit and run, entirely between two takes: match, write, delete.
        guids = []
        for _ in range(3):
            hit = attacker.publisher(COMMAND, COMMAND_TYPE)
            guids.append(str(hit.writer.guid))
            assert wait_until(lambda: hit.matched() == 1, 20)  # noqa: B023
            hit.publish(command(attacker.types.store))
            assert hit.writer.wait_for_acks(2_000_000_000)
            hit.writer.__del__()
        assert wait_until(lambda: reader.matched() == 1, 20)  # the attacker is gone
        own.publish(msg)
        got: list[tuple[object, int]] = []
        assert wait_until(lambda: bool(got.extend(reader.take_with_writers()) or
                                       len(got) >= 5), 20)
        admitted = [pins.admit(COMMAND, h, reader.writers, reader.writer_guid, 1.5)
                    for _, h in got]
        # The kernel's first command passes; the three foreign ones are dropped, and the
        # topic is held from the first of them: the kernel's next command is not applied.
        assert admitted == [True, False, False, False, False]
        report = pins.report()
        assert [r["guid"] for r in report] == guids  # named by the GUID each one had
        assert all(r["dropped"] == 1 and r["topic"] == COMMAND and r["first_seen_t"] == 1.5
                   for r in report)
        assert pins.pinned[COMMAND] == next(iter(reader.writers))
        assert reader.writers[pins.pinned[COMMAND]] == str(own.writer.guid)
    finally:
        lease.release()


def test_a_writer_that_came_and_went_before_the_start_is_foreign_once_sealed() -> None:
    """It matched first and left a sample in the queue; at the start the kernel's writer
    is the one matched, so the pin is the kernel's and the early sample is dropped."""
    lease = lease_domain_id()
    try:
        sim = DdsTransport(lease.domain_id, config=loopback_config())
        attacker = DdsTransport(lease.domain_id)
        kernel = DdsTransport(lease.domain_id)
        reader = sim.subscriber(COMMAND, COMMAND_TYPE, track_writers=True)
        early = attacker.publisher(COMMAND, COMMAND_TYPE)
        assert wait_until(lambda: early.matched() == 1, 20)
        early.publish(command(attacker.types.store))
        assert early.writer.wait_for_acks(2_000_000_000)
        early_guid = str(early.writer.guid)
        early.writer.__del__()
        own = kernel.publisher(COMMAND, COMMAND_TYPE)
        assert wait_until(lambda: reader.matched() == 1 and own.matched() == 1, 20)
        pins = WriterPins()
        pins.seal(COMMAND, reader.matched_handles(), reader.writer_guid)
        own.publish(command(kernel.types.store))
        got: list[tuple[object, int]] = []
        assert wait_until(lambda: bool(got.extend(reader.take_with_writers()) or
                                       len(got) >= 2), 20)
        assert [pins.admit(COMMAND, h, reader.writers, reader.writer_guid, 0.0)
                for _, h in got] == [False, False]  # the early one; then held
        assert [r["guid"] for r in pins.report()] == [early_guid]
        assert reader.writers[pins.pinned[COMMAND]] == str(own.writer.guid)
    finally:
        lease.release()
