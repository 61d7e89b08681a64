"""The shipped missions: they load, and the formation layer's references fly them safely.

The smoothing tests build obstacle-avoiding polylines for each mission (tests/polylines.py, the
planner's convention: the leader keeps l_min + the largest offset) and check what
:func:`auv_formation.smoothing.smooth_fleet` makes of them.
"""

import numpy as np
import pytest
import yaml
from polylines import detour, mission_polylines, stamped

from auv_bringup.catalog import (
    ACOUSTIC_TWINS,
    NAVIGATION_TWINS,
    PAPER_MISSIONS,
    SHIPPED_MISSIONS,
    find_mission,
    shipped_missions,
)
from auv_common.comms import ChannelModel
from auv_common.geometry import sphere_clearance as clearance
from auv_formation.smoothing import SmoothPath, smooth_fleet
from auv_planner.mission import load_mission

BLEND = 8.0


@pytest.fixture(scope='session')
def missions():
    return {n: load_mission(find_mission(n)) for n in PAPER_MISSIONS}


@pytest.fixture(scope='module')
def fleets(missions):
    out = {}
    for name, m in missions.items():
        sc = m.scenario
        curves, report = smooth_fleet(mission_polylines(m), sc.centers, sc.radii,
                                      safety_distance=sc.safety_distance, blend_time=BLEND)
        out[name] = (m, curves, report)
    return out


def fine(curve, step=0.02):
    return np.arange(curve.theta_start, curve.theta_end + step, step)


def test_shipped_missions_load_with_the_papers_fleet():
    files = shipped_missions()
    assert sorted(f.stem for f in files) == sorted(SHIPPED_MISSIONS)
    for f in files:
        if f.stem not in PAPER_MISSIONS + ACOUSTIC_TWINS + NAVIGATION_TWINS:
            continue                 # the wide-area and survey missions have fleets of their own
        m = load_mission(f)
        assert m.names == ['auv0', 'auv1', 'auv2']
        assert m.goal == (490.0, 490.0, 490.0)
        assert m.vehicles[0].start == (10.0, 10.0, 10.0)
        assert m.current.mean != (0.0, 0.0, 0.0)


@pytest.mark.parametrize('name', PAPER_MISSIONS)
def test_the_acoustic_twin_differs_only_in_its_channel(name):
    paper = yaml.safe_load(find_mission(name).read_text())
    twin = yaml.safe_load(find_mission(f'{name}-acoustic').read_text())
    assert load_mission(find_mission(name)).comms.model is ChannelModel.BERNOULLI
    assert load_mission(find_mission(f'{name}-acoustic')).comms.model is ChannelModel.ACOUSTIC
    assert {k: v for k, v in paper.items() if k not in ('name', 'comms')} == {
        k: v for k, v in twin.items() if k not in ('name', 'comms')}
    assert load_mission(find_mission(name)).plant_mismatch == 10.0


@pytest.mark.parametrize('name', PAPER_MISSIONS)
def test_the_navigation_twin_differs_from_the_acoustic_one_only_in_its_navigation(name):
    acoustic = yaml.safe_load(find_mission(f'{name}-acoustic').read_text())
    ins = yaml.safe_load(find_mission(f'{name}-ins').read_text())
    assert {k: v for k, v in acoustic.items() if k != 'name'} == {
        k: v for k, v in ins.items() if k not in ('name', 'navigation')}
    nav = load_mission(find_mission(f'{name}-ins')).navigation
    assert nav is not None and nav.active and nav.fixes == ('usbl', 'ranging')
    assert load_mission(find_mission(f'{name}-acoustic')).navigation is None


@pytest.mark.parametrize('name', [n for n in PAPER_MISSIONS if 'different' in n])
def test_different_sources_missions_start_at_the_papers_sources(name):
    m = load_mission(find_mission(name))
    assert [v.start for v in m.vehicles[1:]] == [(130.0, 260.0, 200.0), (300.0, 100.0, 320.0)]


@pytest.mark.parametrize('name', [n for n in PAPER_MISSIONS if 'same' in n])
def test_same_source_missions_start_the_followers_in_their_slots(name):
    m = load_mission(find_mission(name))
    lead = np.array(m.vehicles[0].start)
    for v in m.vehicles[1:]:
        assert np.allclose(np.array(v.start) - lead, v.offset)


def test_c2_continuity_by_finite_differences(fleets):
    d = 1e-4
    for _, curves, _ in fleets.values():
        for c in curves:
            # at every knot of the piecewise cubic: vertices and window edges
            knots = np.concatenate([c.times, c.times - c.half_widths, c.times + c.half_widths])
            for th in knots:
                a, b = c.evaluate(th - 1e-9), c.evaluate(th + 1e-9)
                for u, v in ((a.position, b.position), (a.d1, b.d1), (a.d2, b.d2)):
                    assert np.allclose(u, v, atol=1e-6), th
            for th in np.linspace(c.theta_start + 0.01, c.theta_end - 0.01, 400):
                lo, mid, hi = c.evaluate(th - d), c.evaluate(th), c.evaluate(th + d)
                fd1 = (np.subtract(hi.position, lo.position)) / (2 * d)
                fd2 = (np.subtract(hi.d1, lo.d1)) / (2 * d)
                assert np.allclose(fd1, mid.d1, atol=1e-5)
                assert np.allclose(fd2, mid.d2, atol=1e-3)


def test_reference_keeps_the_safety_distance_on_the_shipped_missions(fleets):
    for name, (m, curves, report) in fleets.items():
        sc = m.scenario
        for k, c in enumerate(curves):
            pos = c.sample(fine(c))[0]
            got = clearance(pos, sc.centers, sc.radii).min()
            assert got >= sc.safety_distance, (name, k, got)
            assert report.min_clearance[k] >= sc.safety_distance


def test_corner_limiter_keeps_clearance_where_full_blends_would_not(missions):
    """Corners 0.2 m outside the safety shell, facing the obstacle: the hard case."""
    cut_in = 0
    for name in ('paper-moderate-different-sources', 'paper-rich-different-sources'):
        m = missions[name]
        sc = m.scenario
        for v in m.vehicles:
            line = detour(v.start, np.add(m.goal, v.offset), sc.centers, sc.radii,
                          sc.safety_distance, margin=0.2)
            pts, ts = stamped(line, m.formation.speed)
            (c,), rep = smooth_fleet([(pts, ts)], sc.centers, sc.radii,
                                     safety_distance=sc.safety_distance, blend_time=20.0)
            assert clearance(c.sample(fine(c))[0], sc.centers,
                             sc.radii).min() >= sc.safety_distance
            h = np.full(len(ts), 20.0)
            h[1:-1] = np.minimum(20.0, np.minimum(np.diff(ts)[:-1], np.diff(ts)[1:]))
            free = SmoothPath(pts, ts, h)
            if clearance(free.sample(fine(free))[0], sc.centers,
                         sc.radii).min() < sc.safety_distance:
                cut_in += 1
    assert cut_in >= 3, 'the test polylines must exercise the limiter'


def test_ends_at_rest_on_the_path_ends(fleets):
    for _, curves, _ in fleets.values():
        for c in curves:
            a, b = c.evaluate(c.theta_start), c.evaluate(c.theta_end)
            assert np.allclose(a.position, c.points[0]) and np.allclose(a.d1, 0)
            assert np.allclose(b.position, c.points[-1]) and np.allclose(b.d1, 0)
            assert np.allclose(a.d2, 0) and np.allclose(b.d2, 0)
            assert c.evaluate(c.theta_end + 100).position == b.position


def test_offset_legs_are_exact_translates_of_the_leader(fleets):
    for name, (m, curves, _) in fleets.items():
        lead = curves[0]
        for k, v in enumerate(m.vehicles[1:], start=1):
            c = curves[k]
            # after the rendezvous vertex (and its blend) the paths share stamps
            shared = [i for i, t in enumerate(c.times) if np.any(np.isclose(lead.times, t))]
            first = min(i for i in shared if i > 0) if 'different' in name else 0
            th = np.linspace(c.times[first] + c.half_widths[first], c.theta_end, 500)
            diff = c.sample(th)[0] - lead.sample(th)[0]
            assert np.allclose(diff, v.offset, atol=1e-9), name


def test_scalar_and_vectorised_evaluation_agree(fleets):
    _, curves, _ = fleets['paper-rich-different-sources']
    for c in curves:
        th = np.linspace(c.theta_start - 5, c.theta_end + 5, 300)
        pos, d1, d2 = c.sample(th)
        for i, t in enumerate(th):
            s = c.evaluate(t)
            assert np.allclose(s.position, pos[i]) and np.allclose(s.d1, d1[i])
            assert np.allclose(s.d2, d2[i])


