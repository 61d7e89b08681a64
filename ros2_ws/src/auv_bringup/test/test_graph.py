"""The graph of a mission: how many processes a fleet gets, within the discovery limit."""

import pytest

from auv_bringup.graph import PARTICIPANTS, SPARE_PARTICIPANTS, vehicle_groups


@pytest.mark.parametrize('n', [1, 7, 10, 22, 25, 60])
def test_vehicle_groups_keep_every_vehicle_once_within_the_limit(n):
    names = [f'auv{k}' for k in range(n)]
    groups = vehicle_groups(names, others=7)
    assert [v for g in groups for v in g] == names                 # each once, in order
    assert len(groups) + 7 <= PARTICIPANTS - SPARE_PARTICIPANTS    # discovery reaches all
    assert max(map(len, groups)) - min(map(len, groups)) <= max(map(len, groups)) // 2 + 1
    # no more per process than the limit asks: one fewer per process would not fit
    per = max(map(len, groups))
    if per > 1:
        assert -(-n // (per - 1)) + 7 > PARTICIPANTS - SPARE_PARTICIPANTS


def fleet_mission(tmp_path, n: int):
    """The rich mission with a chain of n vehicles on a 12 m grid: (path, Mission)."""
    import yaml

    from auv_bringup.catalog import find_mission
    from auv_planner.mission import load_mission

    doc = yaml.safe_load(find_mission('paper-rich-same-source').read_text())
    grid = [(12.0 * (k % 5), 12.0 * (k // 5), 0.0) for k in range(n)]
    doc['vehicles'] = [{'name': f'auv{k}', 'start': [10.0 + x, 10.0 + y, 10.0],
                        'offset': [-x, -y, z]} for k, (x, y, z) in enumerate(grid)]
    doc['formation'] = {'edges': [[f'auv{k}', f'auv{k + 1}'] for k in range(n - 1)],
                        'range': 600.0}
    path = tmp_path / 'fleet.yaml'
    path.write_text(yaml.safe_dump(doc))
    return path, load_mission(path)


@pytest.mark.parametrize('n', [3, 10, 25])
@pytest.mark.parametrize('compose, per_process', [(True, None), (False, None), (True, 2)])
def test_a_mission_run_composes_as_its_options_say_and_stays_within_the_limit(
        tmp_path, n, compose, per_process):
    """What auv-mission and the benchmarks start: by default each vehicle's three nodes share
    one process (a default once lost on the way from the run's options to the graph, and 10
    vehicles got 34 processes, beyond what discovery reaches); --no-compose gives a process
    per node, and is refused with one line where that passes the limit."""
    from auv_bringup.graph import GraphError, build_graph
    from auv_bringup.launcher import RunOptions

    path, mission = fleet_mission(tmp_path, n)
    opts = RunOptions(compose=compose, per_process=per_process).graph_options()
    if not compose and 3 * n + 3 > PARTICIPANTS - SPARE_PARTICIPANTS:
        with pytest.raises(GraphError, match=f'--no-compose: {n} vehicles need'):
            build_graph(mission, path, tmp_path / 'params.yaml', opts)
        return
    graph = build_graph(mission, path, tmp_path / 'params.yaml', opts)
    hosts = [p for p in graph.processes if p.vehicles]
    if compose:
        assert {p.executable for p in hosts} == {'auv-vehicle'}
        assert [v for p in hosts for v in p.vehicles] == mission.names
    else:
        assert sorted(p.executable for p in hosts) == sorted(
            ['auv-sim', 'auv-controller', 'auv-formation'] * n)
    # what the run's summary reports of its layout
    assert graph.process_count == len(graph.processes) + 1                  # + the clock
    assert graph.vehicles_per_process == max(len(p.vehicles) for p in hosts)
    if per_process is not None:
        assert max(len(p.vehicles) for p in hosts) == per_process
    elif compose:
        # within the discovery limit (+ the monitor and the clock); a small fleet one apiece
        assert len(graph.processes) + 2 <= PARTICIPANTS - SPARE_PARTICIPANTS
        assert n > 3 or [len(p.vehicles) for p in hosts] == [1, 1, 1]


def test_the_default_run_composes_a_small_fleet_too():
    """Composition is the default at every fleet size: RunOptions() and auv-mission agree."""
    from auv_bringup.launcher import RunOptions
    from auv_bringup.mission import parse_args

    assert RunOptions().graph_options().compose
    assert parse_args(['tiny']).compose and not parse_args(['tiny', '--no-compose']).compose


def test_a_viewed_mission_hosts_its_scene_in_the_launcher_and_paces_its_clock_as_asked(tmp_path):
    """With a bag (or a live view) the scene rides in the launcher's process, fed by the
    monitor, not in a process of its own reading every odometry again; --realtime RATE reaches
    the clock, and the clock waits for as many readers of its verdict as the run has."""
    from auv_bringup.catalog import find_mission
    from auv_bringup.graph import SCENE_PERIOD_S, build_graph
    from auv_bringup.launcher import RunOptions
    from auv_planner.mission import load_mission

    path = find_mission('paper-rich-same-source')
    mission = load_mission(path)
    params = tmp_path / 'params.yaml'
    recorded = build_graph(mission, path, params, RunOptions(
        bag=tmp_path / 'bag', realtime=8.0).graph_options())
    assert 'auv-scene' not in {p.executable for p in recorded.processes}
    assert recorded.scene_args == ('--ros-args', '--params-file', str(params),
                                   '-r', '__node:=scene')
    assert recorded.parameters['/scene']['vehicles'] == mission.names
    assert recorded.parameters['/scene']['period'] == SCENE_PERIOD_S
    clock = recorded.parameters['/clock']
    assert (clock['realtime'], clock['rate']) == (True, 8.0)
    bare = build_graph(mission, path, params, RunOptions().graph_options())
    assert bare.scene_args is None and '/scene' not in bare.parameters
    assert bare.parameters['/clock']['realtime'] is False
    # the clock's first tick waits for the readers of its verdict, by name: monitor (+
    # recorder); another recorder's reader must not stand in for the monitor's
    assert clock['listener_nodes'] == ['/mission_monitor', '/recorder']
    assert bare.parameters['/clock']['listener_nodes'] == ['/mission_monitor']
    assert 'listeners' not in clock            # the names imply the count (clock_node)
    assert bare.parameters['/clock']['listener_nodes'] == ['/mission_monitor']


@pytest.mark.parametrize('compose, per_process', [(True, None), (False, None), (True, 2)])
def test_vehicle_processes_take_the_cpus_in_turn_from_the_offset(tmp_path, compose, per_process):
    """Round-robin by vehicle (or by group of vehicles sharing a process): a vehicle's nodes
    apart share its CPU, the next vehicle takes the next CPU, the offset turns the wheel, and
    nothing but a vehicle's process is pinned."""
    from auv_bringup.graph import build_graph
    from auv_bringup.launcher import RunOptions

    path, mission = fleet_mission(tmp_path, 5)
    opts = RunOptions(compose=compose, per_process=per_process).graph_options()
    graph = build_graph(mission, path, tmp_path / 'params.yaml', opts)
    hosts = [p for p in graph.processes if p.vehicles]
    units = list(dict.fromkeys(p.vehicles for p in hosts))       # vehicles or groups, in order
    cpus = graph.vehicle_cpus([4, 6, 9], offset=7)
    assert set(cpus) == {p.label for p in hosts}
    for p in hosts:
        assert cpus[p.label] == [4, 6, 9][(7 + units.index(p.vehicles)) % 3]
    assert len(units) == (5 if per_process is None else 3)
    assert graph.vehicle_cpus([3]) == {} and graph.vehicle_cpus([]) == {}


def test_a_navigating_vehicles_controller_smooths_the_estimate_and_a_truth_one_does_not():
    from auv_bringup.catalog import find_mission
    from auv_bringup.graph import GraphOptions, node_parameters
    from auv_planner.mission import load_mission

    for name, on_estimate in (('paper-rich-same-source-ins', True),
                              ('paper-rich-same-source', False)):
        path = find_mission(name)
        params = node_parameters(load_mission(path), path, GraphOptions())
        for ns in ('auv0', 'auv1', 'auv2'):
            ctl = params[f'/{ns}/controller']
            if on_estimate:                 # auv_common.navspec: velocity_filter, boundary_layer
                assert ctl['velocity_filter'] == 3.0
                assert ctl['phi'] == [0.3, 0.3, 0.3, 0.02]
                # and learns its model's error from the IMU, sampled every step
                assert ctl['velocity_disturbance'] == 5.0 and ctl['imu_steps'] == 1
            else:                           # the paper's law on the truth, as before
                assert 'velocity_filter' not in ctl and 'phi' not in ctl
                assert 'velocity_disturbance' not in ctl
