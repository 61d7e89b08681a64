"""Validated configuration of the two nodes, built from a flat mapping of parameter values.

The keys are the ROS parameter names (see the package README); the launcher writes them from
the mission (auv_bringup.graph). Every bad value raises
:class:`~auv_formation.errors.ConfigError` naming the parameter and the value.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from auv_common.loss import LossModel
from auv_formation.channel import ChannelConfig
from auv_formation.consensus import ConsensusParams
from auv_formation.errors import ConfigError
from auv_formation.graph import check_names, neighbours_of, parse_edges
from auv_formation.potential import PotentialParams


@dataclass(frozen=True)
class FormationSettings:
    names: tuple[str, ...]
    index: int
    edges: tuple[tuple[int, int], ...]
    safety_distance: float          # l_min, m
    dt: float                       # lockstep step, s
    blend_time: float               # corner blend half-width (max), s
    min_blend: float                # s
    consensus: ConsensusParams
    frame_id: str

    @property
    def neighbours(self) -> tuple[int, ...]:
        return neighbours_of(self.edges, self.index)

    @property
    def theta_start(self) -> float:
        """Every vehicle's theta at the first step: the start blend begins there, s."""
        return -self.blend_time


def _pos(values, key, *, zero_ok=False) -> float:
    v = values[key]
    if not (isinstance(v, int | float) and math.isfinite(v) and (v >= 0 if zero_ok else v > 0)):
        raise ConfigError(key, 'must be a non-negative number' if zero_ok
                          else 'must be a positive number', v)
    return float(v)


def formation_settings(values: Mapping[str, Any], name: str) -> FormationSettings:
    """Settings of the formation node of vehicle ``name`` (one of ``values['vehicles']``)."""
    names = check_names(values['vehicles'])
    if name not in names:
        raise ConfigError('name', f'must be one of vehicles={list(names)} (defaults to the '
                          f'node namespace)', name)
    edges = parse_edges(names, values['edges'])
    safety = _pos(values, 'safety_distance', zero_ok=True)
    collision = float(values['collision_distance'])
    if collision < 0:
        collision = 2.0 * safety
    try:
        pot = PotentialParams(
            sync_weight=_pos(values, 'sync_weight'),
            collision_distance=collision,
            separation_margin=_pos(values, 'separation_margin'),
            separation_gain=_pos(values, 'separation_gain', zero_ok=True),
            comm_range=_pos(values, 'range'),
            range_margin=_pos(values, 'range_margin'),
            range_gain=_pos(values, 'range_gain', zero_ok=True))
    except ConfigError as exc:
        key = {'comm_range': 'range', 'collision_distance': 'collision_distance'}.get(exc.key,
                                                                                    exc.key)
        raise ConfigError(key, exc.problem, exc.value) from None
    cons = ConsensusParams(
        beta=values['beta'], delta_c=values['delta_c'], epsilon=values['epsilon'],
        theta_dot_max=values['theta_dot_max'], max_lead=values['max_lead'],
        age_limit=values['age_limit'], tau=values['tau'],
        lag_tolerance=values['lag_tolerance'], lag_stop=values['lag_stop'], potential=pot)
    dt = _pos(values, 'dt')
    if dt > 1.0:
        raise ConfigError('dt', 'must be at most 1 s', dt)
    blend, min_blend = _pos(values, 'blend_time'), _pos(values, 'min_blend')
    if min_blend > blend:
        raise ConfigError('min_blend', f'must not exceed blend_time={blend:g}', min_blend)
    frame = values['frame_id']
    if not frame:
        raise ConfigError('frame_id', 'must not be empty', frame)
    return FormationSettings(names, names.index(name), edges, safety, dt, blend, min_blend,
                             cons, frame)


def channel_settings(values: Mapping[str, Any]) -> tuple[tuple[str, ...], ChannelConfig]:
    """Fleet names and the channel configuration."""
    names = check_names(values['vehicles'])
    try:
        model = LossModel(values['model'])
    except ValueError:
        raise ConfigError('model', f'must be one of {[m.value for m in LossModel]}',
                          values['model']) from None
    cfg = ChannelConfig(len(names), parse_edges(names, values['edges']),
                        comm_range=values['range'], dropout=values['dropout'],
                        delay=values['delay'], dt=values['dt'], model=model,
                        burst_length=values['burst_length'])
    if cfg.dt > 1.0:
        raise ConfigError('dt', 'must be at most 1 s', cfg.dt)
    return names, cfg
