"""The base of every component's params model and the scalar types they share.

A params model is the contract between compile and run for one plan node: the compiler
fills it (from the description, the options and ``--set`` overrides, each validated by
the model), the runtime component of the same kind reads only its own node's params.
Overridable scalars are the top-level fields of each model; nested tuples are derived
and not overridable. Each kind's model lives in its declaration (``openral_cfg/kinds``);
the safety kernel's in ``openral_cfg/safety/params.py``.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

Topic = Annotated[str, Field(pattern=r"^(/[A-Za-z][A-Za-z0-9_]*)+$", max_length=256)]

Rate = Annotated[float, Field(gt=0, le=1000, allow_inf_nan=False)]

Probability = Annotated[float, Field(gt=0, lt=1, allow_inf_nan=False)]

# The kernel's check names: part of the plan, the kernel's status and the report.
KernelCheck = Literal["envelope", "self_collision", "world_voxel"]


class Params(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
