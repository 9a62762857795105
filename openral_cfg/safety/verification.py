"""The token plan verification hands to the safety kernel.

The kernel starts only with a ``PlanVerification`` for the exact plan it was built from;
only ``issue()`` (called by ``compiler.verify.verify``, through ``trust.verify_for_run``,
after the hash, the description or signature, wiring, posture and re-derivation checks
pass) makes one. This is a guard against a harness or code path that skips
verification by accident (the old check accepted any non-empty hash string); it is not
a cryptographic capability: code in the same process could still import the seal.
"""

from __future__ import annotations

from dataclasses import dataclass, field

_SEAL = object()


@dataclass(frozen=True)
class PlanVerification:
    plan_hash: str
    _seal: object = field(repr=False, compare=False, default=None)

    def __post_init__(self) -> None:
        if self._seal is not _SEAL:
            raise TypeError("a PlanVerification is issued by plan verification only")
        if len(self.plan_hash) != 64:
            raise ValueError("a verified plan has a sha256 plan_hash")

    def covers(self, plan_hash: str) -> bool:
        return bool(plan_hash) and plan_hash == self.plan_hash


def issue(plan_hash: str) -> PlanVerification:
    """For ``compiler.verify.verify`` only: the plan with this hash passed every check."""
    return PlanVerification(plan_hash, _SEAL)


class KernelRefused(RuntimeError):
    """The plan's posture fails the runtime re-check (OR502) or the kernel has no
    verification token for its plan (OR510); the kernel will not start."""

    def __init__(self, message: str, code: str = "OR502") -> None:
        super().__init__(message)
        self.code = code
