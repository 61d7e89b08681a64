"""The blended reference is C2, keeps l_min from obstacles, and keeps offset legs translates."""

import numpy as np
import pytest

from auv_formation.errors import PathError
from auv_formation.smoothing import SmoothPath, clearance, smooth_fleet

BLEND = 8.0


@pytest.fixture(scope='module')
def fleets(shipped_missions, mission_paths):
    out = {}
    for name, m in shipped_missions.items():
        sc = m.scenario
        curves, report = smooth_fleet(mission_paths[name], sc.centers, sc.radii,
                                      safety_distance=sc.safety_distance, blend_time=BLEND)
        out[name] = (m, curves, report)
    return out


def fine(curve, step=0.02):
    return np.arange(curve.theta_start, curve.theta_end + step, step)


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


def test_corner_limiter_keeps_clearance_where_full_blends_would_not(shipped_missions,
                                                                  polyline_tools):
    """Corners 0.2 m outside the safety shell, facing the obstacle: the hard case."""
    cut_in = 0
    for name in ('paper-moderate-different-sources', 'paper-rich-different-sources'):
        m = shipped_missions[name]
        sc = m.scenario
        for v in m.vehicles:
            line = polyline_tools.detour(v.start, np.add(m.goal, v.offset), sc.centers,
                                         sc.radii, sc.safety_distance, margin=0.2)
            pts, ts = polyline_tools.stamped(line, m.formation.speed)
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


def test_translation_invariance():
    pts = np.array([[0, 0, 0], [10, 0, 0], [10, 10, 5], [30, 10, 5.0]])
    c = SmoothPath(pts, [0, 5, 12, 20], [3, 2, 2, 3])
    t = c.translated([1, 2, 3])
    th = np.linspace(-3, 23, 100)
    assert np.allclose(t.sample(th)[0] - c.sample(th)[0], [1, 2, 3])
    assert np.allclose(t.sample(th)[1], c.sample(th)[1])


def test_bad_paths_are_refused():
    with pytest.raises(PathError, match='increase'):
        smooth_fleet([(np.array([[0, 0, 0], [1, 0, 0.0]]), np.array([1.0, 0.0]))], [], [],
                     safety_distance=1.0, blend_time=1.0)
    with pytest.raises(PathError):
        smooth_fleet([(np.array([[0, 0, 0], [1, 0, 0.0]]), np.array([0.0, 0.0]))], [], [],
                     safety_distance=1.0, blend_time=1.0)
