"""The numpy-only polyline helpers: one path, and a population of them at once."""

import numpy as np

from auv_planner.polyline import resample, resample_batch


def test_the_batch_resamples_each_path_as_resample_does():
    rng = np.random.default_rng(3)
    paths = rng.uniform(-50.0, 50.0, size=(7, 6, 3))
    paths[2, 3] = paths[2, 2]                     # a zero-length segment
    out = resample_batch(paths, 9)
    assert out.shape == (7, 9, 3)
    for p, q in zip(paths, out, strict=True):
        assert np.allclose(q, resample(p, 7), atol=1e-9)
    assert np.allclose(out[:, 0], paths[:, 0]) and np.allclose(out[:, -1], paths[:, -1])
