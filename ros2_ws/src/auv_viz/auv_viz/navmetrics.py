"""How well each vehicle knows where it is: its navigation estimate against the truth.

The figures the mission summary, ``auv-plot`` and ``auv-bench navigation`` report, written once:
the error of the believed position, its RMS and maximum, the dead-reckoning drift as a share
of the distance travelled, and the filter's consistency, the share of steps at which the true
position lies inside the filter's 3-sigma ellipsoid (a chi-square test with three degrees of
freedom at the 3-sigma probability, 99.73 %). A consistent filter scores near 99.7 %; an
overconfident one, whose ellipsoid is too small, far below. That share cannot see a filter
that is too unsure: an ellipsoid ten times too large holds the truth as surely. The average
normalised estimation error squared (NEES, the mean over steps of e' P^-1 e, e the position
error and P its covariance) sees both: 3 (the degrees of freedom) for a consistent filter,
above for an overconfident one, below for an underconfident one (3 / c^2 for a filter whose
sigma is c times what its errors are).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Squared Mahalanobis radius of the 3-sigma ellipsoid in three dimensions: the chi-square
#: quantile with 3 degrees of freedom at 0.9973 (scipy.stats.chi2.ppf(0.9973, 3)).
CHI2_3SIGMA_3D = 14.1563


@dataclass(frozen=True)
class NavigationFigures:
    """One vehicle's navigation figures over a run (NaN where nothing was measured).

    Attributes
    ----------
    error_rms_m, error_max_m : float
        RMS and largest distance between the believed and the true position [m].
    final_error_m : float
        That distance at the vehicle's last step [m].
    distance_m : float
        Distance the vehicle truly travelled [m].
    drift_percent : float
        Final error over distance travelled, in percent (what dead reckoning drifts).
    consistency : float
        Share of steps at which the truth lies inside the 3-sigma ellipsoid, in [0, 1].
    nees : float
        Average normalised estimation error squared of the position (3 when consistent).
    """

    error_rms_m: float
    error_max_m: float
    final_error_m: float
    distance_m: float
    drift_percent: float
    consistency: float
    nees: float = math.nan


def navigation_errors(truth: np.ndarray, belief: np.ndarray) -> np.ndarray:
    """Distance between believed and true positions [m].

    Parameters
    ----------
    truth, belief : numpy.ndarray
        (..., T, 3) positions in map_ned [m] (NaN rows: a step not seen).

    Returns
    -------
    numpy.ndarray
        (..., T) errors [m], NaN where either is missing.
    """
    return np.linalg.norm(np.asarray(belief, float) - np.asarray(truth, float), axis=-1)


def normalised_errors(truth: np.ndarray, belief: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """The normalised estimation error squared e' P^-1 e of each step (e = truth - belief).

    Parameters
    ----------
    truth, belief : numpy.ndarray
        (T, 3) positions [m].
    cov : numpy.ndarray
        (T, 3, 3) covariance of the believed position [m^2].

    Returns
    -------
    numpy.ndarray
        (T,) squared Mahalanobis distances, NaN where a row is missing or the covariance is
        not positive definite.
    """
    e = np.asarray(truth, float) - np.asarray(belief, float)
    cov = np.asarray(cov, float)
    out = np.full(len(e), np.nan)
    ok = np.isfinite(e).all(axis=1) & np.isfinite(cov).all(axis=(1, 2))
    sym = np.where(ok[:, None, None], cov, np.eye(3))
    ok &= np.linalg.eigvalsh(0.5 * (sym + np.swapaxes(sym, 1, 2))).min(axis=1) > 0
    if ok.any():
        out[ok] = np.einsum('ti,ti->t', e[ok],
                            np.linalg.solve(cov[ok], e[ok][..., None])[..., 0])
    return out


def inside_3sigma(truth: np.ndarray, belief: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """Whether each true position lies inside the believed 3-sigma ellipsoid: (T,) float, 1.0
    inside, 0.0 outside, NaN where :func:`normalised_errors` is (arguments as there)."""
    d2 = normalised_errors(truth, belief, cov)
    return np.where(np.isfinite(d2), (d2 <= CHI2_3SIGMA_3D).astype(float), np.nan)


def _heading_offsets(true_yaw: np.ndarray, believed_yaw: np.ndarray) -> np.ndarray:
    """|believed - true heading| [rad] per step, wrapped to [0, pi] (NaN where unknown)."""
    d = np.asarray(believed_yaw, float) - np.asarray(true_yaw, float)
    return np.abs((d + np.pi) % (2.0 * np.pi) - np.pi)


def heading_errors(true_yaw: np.ndarray, believed_yaw: np.ndarray) -> tuple[float, float]:
    """RMS and largest |believed - true heading| [deg] over the steps known in both, each
    difference wrapped to [-180, 180) deg; NaN, NaN without one. The position figures cannot
    see a heading the filter has wrong while its fixes hold the position."""
    d = np.degrees(_heading_offsets(true_yaw, believed_yaw))
    d = d[np.isfinite(d)]
    if not d.size:
        return math.nan, math.nan
    return float(np.sqrt(np.mean(d ** 2))), float(d.max())


def heading_consistency(true_yaw: np.ndarray, believed_yaw: np.ndarray,
                        yaw_var: np.ndarray) -> float:
    """Share of the steps known in all three where the true heading lies within 3 sigma of
    the believed one, sigma^2 the filter's yaw variance [rad^2] (the difference wrapped to
    [-pi, pi)); NaN without such a step. A filter sure of a heading it has wrong scores low
    here while its fixes keep the position consistent."""
    d = _heading_offsets(true_yaw, believed_yaw)
    var = np.asarray(yaw_var, float)
    ok = np.isfinite(d) & np.isfinite(var) & (var >= 0)
    if not ok.any():
        return math.nan
    return float(np.mean(d[ok] <= 3.0 * np.sqrt(var[ok])))


def heading_figures(true_yaw: np.ndarray, believed_yaw: np.ndarray, yaw_var: np.ndarray
                    ) -> dict[str, float]:
    """A vehicle's heading figures as the mission summary and ``auv-bench navigation`` report
    them: ``heading_error_rms_deg``, ``heading_error_max_deg`` (:func:`heading_errors`) and
    ``heading_consistency`` (:func:`heading_consistency`)."""
    rms, worst = heading_errors(true_yaw, believed_yaw)
    return {'heading_error_rms_deg': rms, 'heading_error_max_deg': worst,
            'heading_consistency': heading_consistency(true_yaw, believed_yaw, yaw_var)}


def figures(truth: np.ndarray, belief: np.ndarray, cov: np.ndarray) -> NavigationFigures:
    """A vehicle's :class:`NavigationFigures` from its (T, 3) true and believed positions
    and the (T, 3, 3) covariances of the belief (steps missing in either are left out)."""
    truth = np.asarray(truth, float)
    err = navigation_errors(truth, belief)
    seen = np.isfinite(err)
    if not seen.any():
        nan = math.nan
        return NavigationFigures(nan, nan, nan, nan, nan, nan, nan)
    e = err[seen]
    path = truth[np.isfinite(truth).all(axis=1)]
    distance = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()) if len(path) > 1 else 0.0
    d2 = normalised_errors(truth, belief, cov)
    known = np.isfinite(d2)
    final = float(e[-1])
    return NavigationFigures(
        error_rms_m=float(np.sqrt(np.mean(e ** 2))), error_max_m=float(e.max()),
        final_error_m=final, distance_m=distance,
        drift_percent=100.0 * final / distance if distance > 0 else math.nan,
        consistency=float(np.mean(d2[known] <= CHI2_3SIGMA_3D)) if known.any() else math.nan,
        nees=float(np.mean(d2[known])) if known.any() else math.nan)


def covariance_from_upper(upper: np.ndarray) -> np.ndarray:
    """(..., 3, 3) symmetric covariances from (..., 6) upper triangles [xx, xy, xz, yy, yz,
    zz], as the monitor keeps them."""
    u = np.asarray(upper, float)
    xx, xy, xz, yy, yz, zz = (u[..., i] for i in range(6))
    return np.stack([np.stack([xx, xy, xz], -1), np.stack([xy, yy, yz], -1),
                     np.stack([xz, yz, zz], -1)], -2)
