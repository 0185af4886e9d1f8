"""Kochanek-Bartels and monotone cubic interpolation, against independent evaluations and by hand."""

from __future__ import annotations

import numpy as np
import pytest
import splines
from scipy.interpolate import PchipInterpolator

from synthesis import tcb


def _random_keys(seed: int, k: int, dim: int | None):
    rng = np.random.default_rng(seed)
    times = np.cumsum(rng.uniform(0.05, 1.5, k)) - 0.3  # uneven, real times
    shape = (k,) if dim is None else (k, dim)
    values = rng.normal(size=shape)
    params = rng.uniform(-1.0, 1.0, (k, 3))
    return times, values, params


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("dim", [None, 3])
def test_matches_splines_package_with_natural_ends(seed: int, dim: int | None) -> None:
    times, values, params = _random_keys(seed, 8, dim)
    tq = np.linspace(times[0], times[-1], 701)
    ref = splines.KochanekBartels(
        values if dim else values[:, None], grid=times, tcb=params[1:-1], endconditions="natural"
    ).evaluate(tq)
    got = tcb.evaluate(times, values, params, tq, end="natural")
    np.testing.assert_allclose(got if dim else got[:, None], ref, atol=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_matches_splines_package_with_zero_velocity_ends(seed: int) -> None:
    times, values, params = _random_keys(100 + seed, 6, 3)
    tq = np.linspace(times[0], times[-1], 333)
    zero = [0.0, 0.0, 0.0]
    ref = splines.KochanekBartels(
        values, grid=times, tcb=params[1:-1], endconditions=[zero, zero]
    ).evaluate(tq)
    np.testing.assert_allclose(tcb.evaluate(times, values, params, tq), ref, atol=1e-12)


def test_keys_are_interpolated_exactly() -> None:
    times, values, params = _random_keys(7, 10, 3)
    for end in ("clamped", "natural"):
        np.testing.assert_allclose(tcb.evaluate(times, values, params, times, end), values,
                                   atol=1e-14)


def test_catmull_rom_on_a_uniform_grid() -> None:
    # keys t^2 at t = 0..3: Catmull-Rom midpoint of [1, 2] is (-P0 + 9 P1 + 9 P2 - P3)/16 = 2.25.
    times = np.array([0.0, 1.0, 2.0, 3.0])
    values = times**2
    assert tcb.evaluate(times, values, (0, 0, 0), [1.5])[0] == pytest.approx(2.25, abs=1e-14)
    m_in, m_out = tcb.kb_tangents(times, values)
    # interior tangents (P_k+1 - P_k-1)/2: 2 and 4, both sides equal (c = 0)
    np.testing.assert_allclose(m_out[1:3, 0], [2.0, 4.0])
    np.testing.assert_allclose(m_in[1:3, 0], [2.0, 4.0])


def test_non_uniform_tangent_is_the_parabola_slope() -> None:
    # keys t^2 at t = 0, 1, 3: the three-point slope at t = 1 is 2 (d/dt t^2), not the chord mean.
    _, m_out = tcb.kb_tangents([0.0, 1.0, 3.0], [0.0, 1.0, 9.0])
    assert m_out[1, 0] == pytest.approx(2.0)


def test_tension_one_gives_zero_tangents() -> None:
    times = np.array([0.0, 1.0, 2.0, 3.0])
    values = np.array([0.0, 1.0, 4.0, 9.0])
    m_in, m_out = tcb.kb_tangents(times, values, (1.0, 0.3, -0.4))
    assert np.all(m_in == 0.0) and np.all(m_out == 0.0)
    # with zero tangents the segment midpoint is the mean of its keys
    assert tcb.evaluate(times, values, (1, 0, 0), [1.5])[0] == pytest.approx(2.5)


def test_continuity_minus_one_makes_a_corner_and_bias_one_follows_the_incoming_chord() -> None:
    times = np.array([0.0, 1.0, 2.0])
    values = np.array([0.0, 1.0, 4.0])  # chord velocities 1 then 3
    m_in, m_out = tcb.kb_tangents(times, values, (0.0, -1.0, 0.0))
    assert m_in[1, 0] == pytest.approx(1.0) and m_out[1, 0] == pytest.approx(3.0)
    m_in, m_out = tcb.kb_tangents(times, values, (0.0, 0.0, 1.0))
    # b = 1: a = 2, b = 0, c = 2, d = 0 -> both tangents (2 * 1 * 1)/2 = 1 (incoming chord)
    assert m_in[1, 0] == pytest.approx(1.0) and m_out[1, 0] == pytest.approx(1.0)


def test_two_keys_clamped_is_the_cubic_ease() -> None:
    s = np.linspace(0.0, 1.0, 11)
    got = tcb.evaluate([2.0, 4.0], [1.0, 3.0], (0, 0, 0), 2.0 + 2.0 * s)
    np.testing.assert_allclose(got, 1.0 + 2.0 * (3 * s**2 - 2 * s**3), atol=1e-14)
    nat = tcb.evaluate([2.0, 4.0], [1.0, 3.0], (0, 0, 0), 2.0 + 2.0 * s, end="natural")
    np.testing.assert_allclose(nat, 1.0 + 2.0 * s, atol=1e-14)


def test_holds_outside_the_key_range_with_zero_velocity_at_the_ends() -> None:
    times, values, params = _random_keys(3, 5, 3)
    before = tcb.evaluate(times, values, params, [times[0] - 5.0, times[0] - 0.1])
    after = tcb.evaluate(times, values, params, [times[-1] + 0.1, times[-1] + 9.0])
    np.testing.assert_allclose(before, np.tile(values[0], (2, 1)))
    np.testing.assert_allclose(after, np.tile(values[-1], (2, 1)))
    eps = 1e-6
    start = tcb.evaluate(times, values, params, [times[0], times[0] + eps])
    assert np.abs((start[1] - start[0]) / eps).max() < 1e-4


def test_single_key_is_constant() -> None:
    got = tcb.evaluate([1.0], [[1.0, 2.0, 3.0]], (0, 0, 0), [0.0, 1.0, 5.0])
    np.testing.assert_allclose(got, [[1.0, 2.0, 3.0]] * 3)


@pytest.mark.parametrize(
    ("times", "values", "params", "match"),
    [
        ([0.0, 1.0, 1.0], [0.0, 1.0, 2.0], (0, 0, 0), "strictly increasing"),
        ([0.0, 2.0, 1.0], [0.0, 1.0, 2.0], (0, 0, 0), "key 2"),
        ([0.0, 1.0], [0.0, 1.0, 2.0], (0, 0, 0), "shape"),
        ([0.0, 1.0, 2.0], [0.0, np.nan, 2.0], (0, 0, 0), "finite"),
        ([0.0, 1.0, 2.0], [0.0, 1.0, 2.0], (1.5, 0, 0), r"\[-1, 1\]"),
        ([], [], (0, 0, 0), "non-empty"),
    ],
)
def test_bad_keys_are_rejected(times, values, params, match) -> None:
    with pytest.raises(ValueError, match=match):
        tcb.evaluate(times, values, params, [0.5])


def test_unknown_end_condition() -> None:
    with pytest.raises(ValueError, match="end condition"):
        tcb.evaluate([0.0, 1.0], [0.0, 1.0], (0, 0, 0), [0.5], end="closed")  # type: ignore[arg-type]


def test_monotone_matches_scipy_pchip_away_from_the_ends() -> None:
    rng = np.random.default_rng(11)
    times = np.cumsum(rng.uniform(0.1, 1.0, 9))
    values = rng.normal(size=(9, 4))
    ref = PchipInterpolator(times, values, axis=0)
    # interior tangents are the same; ours holds the ends (zero tangent), scipy extrapolates them,
    # so compare on segments 1 .. K-3, which use interior tangents only.
    tq = np.linspace(times[1], times[-2], 400)
    np.testing.assert_allclose(tcb.monotone(times, values, tq), ref(tq), atol=1e-12)


def test_monotone_never_overshoots_and_holds_repeated_keys() -> None:
    times = np.array([0.0, 0.3, 1.0, 1.2, 2.0])
    values = np.array([0.0, 1.0, 1.0, 0.2, 0.9])
    tq = np.linspace(0.0, 2.0, 2001)
    got = tcb.monotone(times, values, tq)
    for k in range(4):
        seg = (tq >= times[k]) & (tq <= times[k + 1])
        lo, hi = sorted(values[k : k + 2])
        assert got[seg].min() >= lo - 1e-12 and got[seg].max() <= hi + 1e-12
    held = (tq >= 0.3) & (tq <= 1.0)
    np.testing.assert_allclose(got[held], 1.0, atol=1e-15)
