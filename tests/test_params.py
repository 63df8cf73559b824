"""Noise validates itself: each bad value raises ValueError naming parameter, value and rule."""

import math

import numpy as np
import pytest

from perlin_warp import Noise

BAD = [
    ("frequency", 0.0),
    ("frequency", -1.0),
    ("frequency", math.nan),
    ("frequency", math.inf),
    ("frequency", "2"),
    ("frequency", True),
    ("octaves", 0),
    ("octaves", 1000),
    ("octaves", 2.0),
    ("octaves", -3),
    ("lacunarity", 1.0),
    ("lacunarity", 0.5),
    ("lacunarity", 17.0),
    ("lacunarity", math.nan),
    ("gain", 0.0),
    ("gain", -0.5),
    ("gain", 5.0),
    ("gain", math.inf),
    ("seed", 1.5),
    ("seed", 3.0),
    ("seed", "7"),
    ("seed", 2**32),
    ("seed", -(2**31) - 1),
    ("seed", False),
    ("fractal", "fbn"),
    ("fractal", 1),
    ("period", 0.0),
    ("period", -4.0),
    ("period", (4.0, 4.0)),
    ("period", (4.0, math.nan, 4.0)),
    ("period", "abc"),
    ("offset", (1.0, 2.0)),
    ("offset", (0.0, math.inf, 0.0)),
    ("offset", ("a", 0, 0)),
    ("ridge_offset", 0.0),
    ("ridge_offset", 2.5),
    ("basis", "value"),
    ("basis", 0),
    ("warp", -0.5),
    ("warp", 17.0),
    ("warp", math.nan),
    ("warp", "1"),
    ("warp_octaves", 0),
    ("warp_octaves", 25),
    ("warp_octaves", 1.5),
]


@pytest.mark.parametrize("name, value", BAD, ids=[f"{n}={v!r}" for n, v in BAD])
def test_bad_value_raises_naming_parameter_and_value(name, value):
    with pytest.raises(ValueError) as info:
        Noise(**{name: value})
    message = str(info.value)
    assert f"Noise.{name}" in message
    assert repr(value) in message or str(value) in message
    assert "must" in message


def test_period_must_be_whole_cells():
    with pytest.raises(ValueError, match=r"period.*whole number of cells.*frequency="):
        Noise(period=2.5, frequency=1.0)
    # 2.5 * 0.4 = 1 cell: fine
    assert Noise(period=2.5, frequency=0.4).lattice_period == (1, 1, 1)


def test_period_a_fraction_of_a_cell_off_is_refused_at_any_size():
    # The tolerance is in cells, not relative: 1000000.5 cells would tile at 1000000.
    with pytest.raises(ValueError, match=r"whole number of cells \(got 1000000.5\)"):
        Noise(period=1000000.5)
    with pytest.raises(ValueError, match="whole number of cells"):
        Noise(frequency=1000.0, period=200.0001)
    # Rounding of the product in float64 is still fine: 3 periods of 0.1 at frequency 10 are whole cells.
    assert Noise(period=0.1 * 3, frequency=10.0).lattice_period == (3, 3, 3)


def test_period_rules_cover_the_warp_fields_octaves():
    # One main octave, but three warp octaves at lacunarity 2.5 cannot nest.
    with pytest.raises(ValueError, match=r"Noise.lacunarity.*integer when period"):
        Noise(period=4, octaves=1, lacunarity=2.5, warp=1.0, warp_octaves=3)
    with pytest.raises(ValueError, match="float32"):
        Noise(period=2**20, octaves=1, warp=1.0, warp_octaves=8)


def test_a_warp_shift_past_float32_is_refused():
    with pytest.raises(ValueError, match=r"Noise.warp = 16.0 is invalid: over the frequency"):
        Noise(frequency=1.2e-38, warp=16)
    assert Noise(frequency=1e-30, warp=16).warp == 16.0


@pytest.mark.parametrize("name", ["frequency", "offset", "gain", "lacunarity", "ridge_offset", "warp", "period"])
def test_an_int_past_the_float_range_is_named(name):
    with pytest.raises(ValueError, match=rf"Noise.{name} = an integer of 401 digits is invalid"):
        Noise(**{name: 10**400})


def test_period_needs_integer_lacunarity_with_octaves():
    with pytest.raises(ValueError, match=r"Noise.lacunarity.*integer when period"):
        Noise(period=4.0, octaves=3, lacunarity=2.5)
    assert Noise(period=4.0, octaves=1, lacunarity=2.5).lattice_period == (4, 4, 4)


def test_period_too_large_for_float32():
    with pytest.raises(ValueError, match="float32"):
        Noise(period=2**20, octaves=8)


def test_defaults_and_normalisation():
    noise = Noise()
    assert (noise.frequency, noise.octaves, noise.seed, noise.fractal, noise.period) == (1.0, 1, None, "fbm", None)
    assert noise.lattice_period == (0, 0, 0)
    assert Noise(period=(4, None, 2)).lattice_period == (4, 0, 2)
    assert Noise(period=(None, None, None)).period is None
    assert Noise(offset=2).offset == (2.0, 2.0, 2.0)
    assert Noise(fractal="Ridged").fractal == "ridged"
    assert (noise.basis, noise.warp, noise.warp_octaves) == ("perlin", 0.0, None)
    assert Noise(basis="Simplex", fractal="EROSION").basis == "simplex"
    assert Noise(warp=1).warp == 1.0 and isinstance(Noise(warp=1).warp, float)
    assert Noise(octaves=np.int64(3), seed=np.uint32(9)).octaves == 3
    assert Noise(octaves=3, gain=0.5).amplitude_sum == pytest.approx(1.75)
    assert Noise(frequency=2, octaves=3).finest_wavelength == pytest.approx(1 / 8)


def test_frozen_and_hashable():
    noise = Noise(octaves=2)
    with pytest.raises(AttributeError):
        noise.octaves = 3
    assert noise == Noise(octaves=2) and hash(noise) == hash(Noise(octaves=2))


def test_period_needs_the_perlin_basis():
    with pytest.raises(ValueError, match=r"Noise.period = \(4.0, None, 2.0\) is invalid: must be None with basis='simplex'"):
        Noise(basis="simplex", period=(4.0, None, 2.0))
    assert Noise(basis="simplex", period=None).period is None


def test_seeds_of_one_field_compare_and_hash_equal():
    import dataclasses

    # The hash takes seeds modulo 2**32, so -1 and 2**32 - 1 are one field: one Noise.
    assert Noise(seed=-1) == Noise(seed=2**32 - 1)
    assert hash(Noise(seed=-(2**31))) == hash(Noise(seed=2**31))
    assert Noise(seed=-1).seed == -1 and repr(Noise(seed=-1)).count("seed=-1") == 1  # kept as given
    assert Noise(seed=5) != Noise(seed=-5) and Noise(seed=0) != Noise(seed=None)
    assert dataclasses.replace(Noise(seed=-1), octaves=2) == Noise(seed=2**32 - 1, octaves=2)


@pytest.mark.parametrize("name", ["offset", "period"])
@pytest.mark.parametrize("unordered", [{1.0, 2.0, 3.0}, frozenset({1.0, 2.0, 3.0}), {"x": 1.0, "y": 2.0, "z": 3.0}])
def test_per_axis_values_without_an_order_are_refused(name, unordered):
    with pytest.raises(ValueError, match=f"Noise.{name} .*not a set or dict"):
        Noise(**{name: unordered})
