"""Band-limited white noise sources: variance, whiteness, reproducibility."""

import numpy as np
import pytest

from ttdesign.models.systems.noise import NoiseParams, noise_samples


def test_white_with_the_stated_rms():
    params = NoiseParams(1 / 1024, 7, ("a", "b"), (2.0, 0.5))
    x = noise_samples(params, 0, 200_000)
    n = x.shape[0]
    assert x.std(axis=0) == pytest.approx([2.0, 0.5], rel=5 / np.sqrt(n))
    for lag in (1, 2, 1024, 1025):  # also across block boundaries
        r = np.corrcoef(x[:-lag, 0], x[lag:, 0])[0, 1]
        assert abs(r) < 5 / np.sqrt(n)
    assert abs(np.corrcoef(x[:, 0], x[:, 1])[0, 1]) < 5 / np.sqrt(n)


def test_pure_function_of_seed_and_index():
    params = NoiseParams(1 / 1024, 3, ("a",), (1.0,), stream=2)
    whole = noise_samples(params, 0, 5000)
    assert noise_samples(params, 1500, 2000) == pytest.approx(whole[1500:3500])
    other = NoiseParams(1 / 1024, 3, ("a",), (1.0,), stream=1)
    assert abs(np.corrcoef(whole[:, 0], noise_samples(other, 0, 5000)[:, 0])[0, 1]) < 0.1
