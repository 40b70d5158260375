"""kinematics.UniformSpline, the package's one interpolant: its scalar path (``at``,
per control step) equals its vectorised path (``__call__``) on random inputs, and
both interpolate, differentiate and integrate a known function to the cubic's
error bound (5/384 h^4 max|f''''| for the values)."""

import math

import numpy as np
import pytest

from savgs_rig.vehicle import kinematics as kin
from savgs_rig.vehicle.configuration import C1, C2


def _sin_table(n=401, lo=-0.3, hi=3.5):
    return kin.UniformSpline.of(np.sin, lo, hi, n), lo, hi


def test_scalar_and_vectorised_paths_agree_on_random_inputs():
    # inside the grid, on the nodes, below and above it (extrapolated end pieces)
    for tab in (kin.gamma_table(C1), kin.stroke_table(C2), _sin_table()[0]):
        rng = np.random.default_rng(11)
        x = np.concatenate([rng.uniform(tab.lo - 0.5, tab.hi + 0.5, 2000),
                            tab.grid[::97], [tab.lo, tab.hi]])
        vec = tab(x)
        scal = np.array([tab.at(float(v)) for v in x])
        np.testing.assert_array_equal(vec, scal)
        assert type(tab.at(1.0)) is float and type(tab(1.0)) is float


def test_values_derivative_and_integral_of_a_known_function():
    tab, lo, hi = _sin_table()
    h = (hi - lo) / 400
    x = np.random.default_rng(2).uniform(lo, hi, 3000)
    # values: 5/384 h^4 = 3.3e-9 (|sin''''| <= 1); derivative O(h^3) = 8e-7
    assert np.max(np.abs(tab(x) - np.sin(x))) < 5 * h**4 / 384
    assert np.max(np.abs(tab.derivative(x) - np.cos(x))) < h**3
    integ = tab.integral_from(0.5)
    assert np.max(np.abs(integ(x) - (math.cos(0.5) - np.cos(x)))) < 1e-8
    # the node values are exact integrals; between the nodes (0.5 is not one) the
    # cubic through them errs by up to 5/384 h^4 again
    assert integ.at(0.5) == pytest.approx(0.0, abs=5 * h**4 / 384)
    # beyond the grid the end cubic extrapolates (close to sin near the ends)
    assert tab.at(lo - 1e-3) == pytest.approx(math.sin(lo - 1e-3), abs=1e-8)
    assert tab.at(hi + 1e-3) == pytest.approx(math.sin(hi + 1e-3), abs=1e-8)


def test_non_finite_input_gives_nan_not_an_exception():
    # the rig's state check turns a NaN measurement into a ControllerFault
    tab = _sin_table()[0]
    assert math.isnan(tab.at(math.nan))
    assert np.isnan(tab(np.array([math.nan]))).all()
    assert math.isfinite(tab.at(math.inf)) is False


@pytest.mark.parametrize("values,lo,hi,match", [
    ([1.0, 2.0, 3.0], 0.0, 1.0, ">= 4 finite"),
    ([1.0, 2.0, math.nan, 3.0, 4.0], 0.0, 1.0, "1 non-finite"),
    ([[1.0, 2.0, 3.0, 4.0]], 0.0, 1.0, "shape"),
    ([1.0, 2.0, 3.0, 4.0], 1.0, 1.0, "lo < hi"),
    ([1.0, 2.0, 3.0, 4.0], 0.0, math.inf, "lo < hi"),
])
def test_bad_tables_are_refused(values, lo, hi, match):
    with pytest.raises(ValueError, match=match):
        kin.UniformSpline(lo, hi, values)


def test_gamma_table_is_the_exact_gamma_on_the_shared_grid():
    tab = kin.gamma_table(C1)
    assert (tab.lo, tab.hi) == kin.TABLE_RANGE and tab.grid.size == kin.TABLE_POINTS
    np.testing.assert_array_equal(tab.values, kin.gamma(C1, C1.alpha_la_eq, tab.grid))
    d = np.random.default_rng(5).uniform(0.0, math.pi, 500)
    assert np.max(np.abs(tab(d) - kin.gamma(C1, C1.alpha_la_eq, d))) < 1e-12
