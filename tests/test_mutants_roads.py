"""Tests that kill mutants of the ISO 8608 part of savgs_rig/model/roads.py
(notes/mutation-testing.md).

Against the class's definition written out by hand (Iso8608Road docstring, SPEC
section 8): the band over the frequency step 1/L, the PSD's formula at and beyond
the band's edges, and the sum of sinusoids with its coefficients drawn as stated.
"""

import math

import numpy as np
import pytest

from savgs_rig.model import roads


def _by_hand(speed, duration, seed, gd, lo, hi):
    """n_k, a_k, b_k of the docstring: k/L over the band, N(0, G(n_k)/L) each."""
    L = speed * duration
    k = np.arange(math.ceil(lo * L), math.floor(hi * L) + 1)
    n = k / L
    sd = np.sqrt(gd * (n / 0.1) ** -2 / L)
    rng = np.random.default_rng(seed)
    return n, rng.standard_normal(n.size) * sd, rng.standard_normal(n.size) * sd


def test_component_count_is_the_band_over_one_over_l():
    # L = 10 m/s * 3 s = 30 m; band 0.011..2.83 cycles/m: k from ceil(0.33) = 1 to
    # floor(84.9) = 84, 84 sinusoids. At lambda = 0.1: band 0.11..28.3, k 4..849, 846.
    assert roads.iso8608_components(10.0, 3.0) == 84
    assert roads.iso8608_components(10.0, 3.0, 0.1) == 846
    assert roads.Iso8608Road("B", speed=10.0, duration=3.0).n_components == 84
    assert roads.Iso8608Road("B", speed=10.0, duration=3.0, length_scale=0.1
                             ).n_components == 846
    assert roads.Iso8608Road("B", speed=10.0, duration=3.0).length == 30.0
    # a road too short to hold one frequency of the band: none
    assert roads.iso8608_components(0.01, 1.0) == 0
    # exact edges count: L = 1000 m, k = 11 .. 2830
    assert roads.iso8608_components(100.0, 10.0) == 2820


def test_psd_formula_and_band_edges_inclusive():
    road = roads.Iso8608Road("D", length_scale=0.5)
    gd = 0.5 * 1024e-6
    lo, hi = 0.011 / 0.5, 2.83 / 0.5
    n = np.array([lo, 0.1, 1.0, hi, lo * (1 - 1e-9), hi * (1 + 1e-9), 0.0])
    want = [gd * (lo / 0.1) ** -2, gd, gd * 0.01, gd * (hi / 0.1) ** -2, 0.0, 0.0, 0.0]
    np.testing.assert_allclose(road.psd(n), want, rtol=1e-14, atol=0.0)
    assert road.psd(0.1) == pytest.approx(gd, rel=1e-15)


@pytest.mark.parametrize("scale", [1.0, 0.2])
def test_height_and_velocity_are_the_stated_sum_of_sinusoids(scale):
    speed, duration, seed = 12.0 * scale, 4.0, 9
    road = roads.Iso8608Road("C", speed=speed, duration=duration, length_scale=scale,
                             seed=seed)
    n, a, b = _by_hand(speed, duration, seed, scale * 256e-6, 0.011 / scale, 2.83 / scale)
    t = np.linspace(0.0, duration, 97)
    ph = 2 * math.pi * np.outer(t * speed, n)
    z = np.cos(ph) @ a + np.sin(ph) @ b
    om = 2 * math.pi * n * speed
    v = np.sin(ph) @ (-a * om) + np.cos(ph) @ (b * om)
    scale_z, scale_v = np.max(np.abs(z)), np.max(np.abs(v))
    np.testing.assert_allclose(road.height(t), z - z[0], rtol=0, atol=1e-12 * scale_z)
    np.testing.assert_allclose(road.velocity(t), v, rtol=0, atol=1e-12 * scale_v)
    # shapes: a scalar gives a 0-d result, a 2-D grid keeps its shape
    assert np.ndim(road.height(1.0)) == 0
    assert road.velocity(t.reshape(-1, 1)).shape == (97, 1)
    np.testing.assert_allclose(road.velocity(t.reshape(-1, 1))[:, 0], v, rtol=0,
                               atol=1e-12 * scale_v)


def test_long_time_arrays_are_summed_in_blocks_without_gaps():
    # 84 sinusoids: blocks of 2e6 // 84 = 23809 times; 60001 times span three blocks.
    # Every time, the first and last of each block included, against the direct sum.
    speed, duration, seed = 10.0, 3.0, 5
    road = roads.Iso8608Road("A", speed=speed, duration=duration, seed=seed)
    n, a, b = _by_hand(speed, duration, seed, 16e-6, 0.011, 2.83)
    t = np.linspace(0.0, duration, 60001)
    ph = 2 * math.pi * np.outer(t * speed, n)
    z = np.cos(ph) @ a + np.sin(ph) @ b
    om = 2 * math.pi * n * speed
    v = np.sin(ph) @ (-a * om) + np.cos(ph) @ (b * om)
    np.testing.assert_allclose(road.height(t), z - z[0], rtol=0,
                               atol=1e-12 * np.max(np.abs(z)))
    np.testing.assert_allclose(road.velocity(t), v, rtol=0, atol=1e-12 * np.max(np.abs(v)))


def test_unknown_class_message_lists_every_class():
    with pytest.raises(ValueError, match=r"unknown ISO 8608 class 'Z'; valid: "
                                         r"A, B, C, D, E, F, G, H"):
        roads.Iso8608Road("Z")


def test_defaults():
    # The dataclass's stated defaults: class C at 25 m/s for 6 s, full scale, seed 0.
    r = roads.Iso8608Road()
    assert (r.road_class, r.speed, r.duration, r.length_scale, r.seed) == (
        "C", 25.0, 6.0, 1.0, 0)
