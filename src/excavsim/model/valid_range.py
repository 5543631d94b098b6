"""The model's valid range: why and where a simulation left it (a :class:`Stop`).

The compiled plant core stops a run at a non-finite state, a cylinder at its end stop or a chamber
pressure above relief (:mod:`excavsim.model.plant` translates its status codes); the closed loop
adds a commanded tip pose out of reach.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass


class StopCause(enum.Enum):
    """Why a run left the model's valid range."""

    NON_FINITE = "non-finite state"
    END_STOP = "cylinder at its end stop"
    RELIEF = "pressure above relief"
    UNREACHABLE = "commanded tip pose out of reach"


@dataclass(frozen=True)
class Stop:
    """Where, when and why a simulation stopped before its end."""

    time: float  # [s]
    cause: StopCause
    where: str  # e.g. "boom cylinder, stroke 0" or "arm cylinder head chamber"
    detail: str = ""

    @property
    def message(self) -> str:
        extra = f" ({self.detail})" if self.detail else ""
        return (
            f"simulation stopped at t = {self.time:.4f} s: {self.cause.value}: {self.where}{extra}"
        )
