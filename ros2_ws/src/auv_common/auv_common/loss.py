"""The names of the channel's loss models, shared by the mission schema and the channel."""

from __future__ import annotations

from enum import Enum


class LossModel(Enum):
    """How the channel loses packets (see auv_formation.channel for the laws)."""

    BERNOULLI = 'bernoulli'
    GILBERT_ELLIOTT = 'gilbert-elliott'

    @classmethod
    def names(cls) -> list[str]:
        return [m.value for m in cls]
