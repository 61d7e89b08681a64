"""The one vehicle step the simulator node and the twin share (auv_sim.vehicle)."""

import math

import numpy as np
import pytest

from auv_common.errors import ParameterError
from auv_sim.current import CurrentParams
from auv_sim.dynamics import saturate
from auv_sim.integrator import vehicle_step
from auv_sim.vehicle import Vehicle, VehicleConfig

DT = 0.1
TAU = (400.0, 50.0, -30.0, 20.0)
#: A command beyond every actuator limit (the surge limit is 800 N, say).
HUGE = (1e6, 1e6, 1e6, 1e6)


def config(**changes) -> VehicleConfig:
    base = dict(dt=DT, initial_pose=(10.0, 20.0, 30.0, 3.5), seed=4,
                current=CurrentParams(mean=(0.1, -0.05, 0.0), sigma=(0.02, 0.02, 0.01)))
    return VehicleConfig(**{**base, **changes})


def test_a_step_saturates_holds_the_current_integrates_and_counts():
    v = Vehicle(config())
    assert v.k == 0 and v.eta[3] == pytest.approx(3.5 - 2 * math.pi)   # psi wrapped
    eta, nu, current = v.eta.copy(), v.nu.copy(), v.current.velocity
    v.step(HUGE)
    expected = vehicle_step(v.params, eta, nu, saturate(v.params, HUGE), DT, current)
    assert v.k == 1
    np.testing.assert_array_equal(v.eta, expected.eta)
    np.testing.assert_array_equal(v.nu, expected.nu)
    assert v.current.velocity != current            # the current advanced after the step


def test_the_same_config_flies_the_same_and_another_seed_does_not():
    a, b, c = Vehicle(config()), Vehicle(config()), Vehicle(config(seed=5))
    for _ in range(50):
        for v in (a, b, c):
            v.step(TAU)
    np.testing.assert_array_equal(a.eta, b.eta)
    assert not np.array_equal(a.eta, c.eta)


def test_a_thrust_fault_scales_the_saturated_command_from_its_step():
    healthy, weak = Vehicle(config()), Vehicle(config(thrust_fault_at=0.3,
                                                      thrust_fault_scale=0.25))
    for k in range(6):
        before = weak.eta.copy(), weak.nu.copy(), weak.current.velocity
        healthy.step(HUGE)
        weak.step(HUGE)
        force = saturate(weak.params, HUGE) * (0.25 if k >= 3 else 1.0)
        np.testing.assert_array_equal(weak.eta, vehicle_step(weak.params, *before[:2], force,
                                                             DT, before[2]).eta)
    assert weak.fault_step == 3
    assert np.linalg.norm(weak.eta[:3] - config().initial_pose[:3]) < \
        np.linalg.norm(healthy.eta[:3] - config().initial_pose[:3])


def test_a_planned_loss_is_the_state_of_its_step():
    v = Vehicle(config(lost_at=0.5))
    for _ in range(4):
        v.step(TAU)
        assert not v.lost
    v.step(TAU)
    assert v.k == 5 and v.lost


def test_the_plant_differs_from_the_model_only_where_asked():
    heavy = Vehicle(config(plant=(1.5, 1.0, 1.0)))
    nominal = Vehicle(config())
    assert heavy.params.mass == pytest.approx(1.5 * nominal.params.mass)
    assert heavy.params.X_udot == nominal.params.X_udot
    assert heavy.limits == nominal.limits


def test_from_parameters_reads_the_simulator_table_and_refuses_a_bad_fault_scale():
    values = {'dt': DT, 'initial_pose': [0, 0, 5, 0], 'current_mean': [0, 0, 0],
              'current_sigma': [0, 0, 0], 'current_time_constant': 60.0, 'seed': 3,
              'plant': [1, 1, 1], 'thrust_fault_at': -1.0, 'thrust_fault_scale': 1.0,
              'lost_at': -1.0}
    c = VehicleConfig.from_parameters(values)
    assert (c.initial_pose, c.initial_velocity, c.params_file) == ((0, 0, 5, 0), (0,) * 4, None)
    assert Vehicle(c).fault_step is None and Vehicle(c).lost_step is None
    with pytest.raises(ParameterError, match='thrust_fault_scale'):
        VehicleConfig.from_parameters({**values, 'thrust_fault_scale': 1.5})
