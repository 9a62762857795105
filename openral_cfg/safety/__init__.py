"""The safety kernel, as a package a reviewer can read alone.

The invariant (DESIGN §3, docs/safety/hazard-log.md): the kernel's posture is a set of
checks, ``envelope`` (joint position and velocity limits) and ``self_collision``
(capsule–capsule minus the allowed pairs) are the baseline, and every plan, for every
robot and every flag combination, runs at least the baseline. ``world_voxel`` (capsules
against the world voxel grid, with a margin and fail-closed staleness) is on iff octomap
is on, the kernel check is kept and the robot has capsules; with the check off the
posture is exactly the baseline. Nothing here can remove a baseline check.

This package imports numpy, pydantic and the layers below it only (description, model,
contracts, geometry, topics); ``lint-imports`` holds it to that in CI.

Public functions and types, by module:

- ``posture``: ``decide_posture`` (the only function that decides the posture),
  ``baseline_violations`` and ``is_baseline`` (the invariant as a check),
  ``posture_problems`` (a kernel's params against the runtime floor: checks, topics,
  command in ≠ command out), ``RUNTIME_FLOOR``, ``KNOB_DIRECTION`` (which way a knob may
  move), ``hand_links``, ``testable_link_pairs``, ``GRASP_LIFT_ALLOWANCE_M``.
- ``decide``: ``decide(model, memory, inputs) -> Verdict``, pure (no clock, no TF, no
  I/O), with ``KernelModel``, ``Memory``, ``Inputs``, ``Verdict``, ``Finding``, the typed
  ``Reason`` and ``GraspReason``, and the kernel's constants (``MEASURED_SLACK_RAD``,
  ``MEASURED_SLACK_M``, ``STATE_MAX_AGE_S``).
- ``params``: ``KernelPosture``, ``SafetyKernelParams``, ``BASELINE_CHECKS``.
- ``verification``: ``PlanVerification`` and ``issue`` (the token the kernel needs to
  start, issued only by ``compiler.verify.verify``), ``KernelRefused``.

The component that runs it (``components/safety_kernel.py``) is a shell: it gathers a
tick's inputs from its ports, calls ``decide`` and publishes the verdict.
"""
