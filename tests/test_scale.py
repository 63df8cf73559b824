"""Mesh size: results follow the mesh from 1e-30 to beyond 1e30 units; what float32 cannot hold is refused.

A power-of-two scale is exact in binary floating point: positions, the
bounding-box diagonal, the default frequency and amplitude, and every
product of a length and a frequency scale without rounding, as long as
nothing leaves float32's range. So a mesh scaled by 2^k must give the same
normals and heights, bit for bit, and positions scaled by exactly 2^k. Any
length the kernels square in world units (edge lengths, face normals)
breaks that far from 1.
"""

import re
import warnings

import numpy as np
import pytest
from meshes_for_tests import icosphere

import perlin_warp as pw
from perlin_warp.cli import main
from perlin_warp.params import HESSIAN_FREQUENCIES
from perlin_warp.surface import MIN_DIAGONAL

VERTICES, FACES = icosphere(3)


def displaced(scale: float, option: str):
    mesh = (VERTICES * scale, FACES)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", pw.CoarseMeshWarning)
        if option == "bump":
            return pw.bump(mesh, device="cpu")
        if option == "target edge length":
            return pw.displace(mesh, target_edge_length=0.05 * scale, device="cpu")
        kwargs = {
            "defaults": {},
            "geometric normals": {"normals": "geometric"},
            "crease angle": {"crease_angle": 30.0},
            "subdivide": {"subdivide": 1},
            "vector": {"direction": "vector"},
            "curl": {"direction": "curl"},
            "curl, geometric normals": {"direction": "curl", "normals": "geometric"},
        }[option]
        return pw.displace(mesh, device="cpu", **kwargs)


OPTIONS = ["defaults", "geometric normals", "crease angle", "bump", "subdivide", "target edge length", "vector"]
REFERENCE = {option: displaced(1.0, option) for option in OPTIONS + ["curl", "curl, geometric normals"]}


def assert_scaled_exactly(result, reference, scale):
    assert len(result.vertices) == len(reference.vertices)
    np.testing.assert_array_equal(result.normals, reference.normals)
    np.testing.assert_array_equal(result.height / np.float32(scale), reference.height)
    np.testing.assert_array_equal(result.vertices / scale, reference.vertices)


@pytest.mark.parametrize("exponent", [-80, -30, 30, 90])
@pytest.mark.parametrize("option", OPTIONS)
def test_a_mesh_scaled_by_a_power_of_two_gets_the_same_bits(option, exponent):
    # 2^-80 ~ 8e-25 and 2^90 ~ 1.2e27 units. (Much smaller, offsets along normals with components near
    # 1e-10 become float32 subnormals and lose their last bits: the decimal test below covers 1e-30.)
    # Before the edges were measured in units of the diagonal, the mean edge length under- or
    # overflowed beyond 1e-19 .. 1e19 units (other octaves faded), and the crease test beyond
    # 1e-10 .. 1e10 (every edge a crease: 3840 vertices instead of 642).
    scale = 2.0**exponent
    assert_scaled_exactly(displaced(scale, option), REFERENCE[option], scale)


@pytest.mark.parametrize("exponent", [-50, -40, 40])
def test_curl_displacement_scales_exactly_within_its_frequency_range(exponent):
    # 2^-50 (a mesh 3e-15 across) was refused: the check took the curl's slope as growing with the
    # frequency squared, while the curl of potentials h / frequency has the slope of any other direction.
    scale = 2.0**exponent
    assert_scaled_exactly(displaced(scale, "curl"), REFERENCE["curl"], scale)


@pytest.mark.parametrize("exponent", [-80, 90])
def test_curl_displacement_with_geometric_normals_scales_exactly_at_any_size(exponent):
    scale = 2.0**exponent
    assert_scaled_exactly(displaced(scale, "curl, geometric normals"), REFERENCE["curl, geometric normals"], scale)


@pytest.mark.parametrize("scale", [1e-30, 3e-25, 7e24, 1e30])
def test_every_option_holds_at_decimal_scales(scale):
    # Not powers of two: float32 rounds the scaled positions, so the normals agree to rounding only.
    for option in OPTIONS:
        result, reference = displaced(scale, option), REFERENCE[option]
        assert len(result.vertices) == len(reference.vertices)
        np.testing.assert_allclose(result.normals, reference.normals, atol=2e-5)
        np.testing.assert_allclose(result.vertices / scale, reference.vertices, atol=1e-5)


# 1e-200 and 1e-300: a plain norm of the box squares its extents, which underflow to 0 (no size at all)
@pytest.mark.parametrize("scale", [1e-31, 1e-38, 1e-200, 1e-300])
def test_a_mesh_too_small_for_float32_is_refused_with_its_size(scale):
    with pytest.raises(ValueError, match=r"units across .* under the 1e-30"):
        pw.displace((VERTICES * scale, FACES), device="cpu")
    with pytest.raises(ValueError, match="units across"):
        pw.prepare((VERTICES * scale, FACES), device="cpu")
    # just above the limit (the unit sphere's diagonal is 2 sqrt(3)) it works, to float32 rounding
    scale = MIN_DIAGONAL / 3.0
    result = pw.displace((VERTICES * scale, FACES), device="cpu")
    np.testing.assert_allclose(result.normals, REFERENCE["defaults"].normals, atol=2e-5)
    np.testing.assert_allclose(result.vertices / scale, REFERENCE["defaults"].vertices, atol=1e-5)


def test_the_cli_refuses_a_mesh_too_small_for_float32(tmp_path, capsys):
    src, out = tmp_path / "dust.obj", tmp_path / "out.obj"
    # written by hand: trimesh's OBJ export has fixed decimals, and would write zeros
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in (VERTICES * 1e-33).tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in FACES.tolist()]
    src.write_text("\n".join(lines) + "\n")
    assert main(["displace", str(src), str(out), "--device", "cpu"]) != 0
    err = capsys.readouterr().err
    assert "units across" in err and "Traceback" not in err
    assert not out.exists()


@pytest.mark.parametrize("exponent", [-56, 56])
def test_hessians_scale_exactly_up_to_the_ends_of_their_range(exponent):
    # Points divided by s and a frequency times s: the same lattice coordinates, so the same value,
    # the gradient times s and the Hessian times s^2, exactly (s = 2^56 ~ 7e16 is inside 1e-18 .. 1e18).
    points = np.random.default_rng(3).uniform(-2.0, 2.0, (64, 3))
    noise = pw.Noise(frequency=1.0, octaves=2, seed=4)
    scale = 2.0**exponent
    v1, g1, h1 = pw.sample(points, noise, hessian=True, device="cpu")
    v, g, h = pw.sample(points / scale, pw.Noise(frequency=scale, octaves=2, seed=4), hessian=True, device="cpu")
    np.testing.assert_array_equal(v, v1)
    np.testing.assert_array_equal(g, g1 * np.float32(scale))
    np.testing.assert_array_equal(h, h1 * np.float32(scale) ** 2)
    c1, j1 = pw.curl(points, noise, device="cpu")
    c, j = pw.curl(points / scale, pw.Noise(frequency=scale, octaves=2, seed=4), device="cpu")
    np.testing.assert_array_equal(c, c1)
    np.testing.assert_array_equal(j, j1 * np.float32(scale))


@pytest.mark.parametrize("frequency", [1e-19, 1e19])
def test_hessians_beyond_float32_are_refused_not_returned_as_inf(frequency):
    points = np.zeros((4, 3))
    noise = pw.Noise(frequency=frequency, octaves=2)
    lo, hi = HESSIAN_FREQUENCIES
    with pytest.raises(ValueError, match=re.escape(f"hessian=True needs octave frequencies within {lo:g} .. {hi:g}")):
        pw.sample(points, noise, hessian=True, device="cpu")
    with pytest.raises(ValueError, match="the curl's Jacobian needs"):
        pw.curl(points, noise, device="cpu")
    # values and gradients have no such limit, nor does the curl without its Jacobian
    value, gradient = pw.sample(points, noise, device="cpu")
    assert np.isfinite(value).all() and np.isfinite(gradient).all()
    assert np.isfinite(pw.curl(points, noise, jacobian=False, device="cpu")).all()


def test_curl_displacement_of_a_huge_mesh_needs_geometric_normals():
    mesh = (VERTICES * 2.0**90, FACES)
    with pytest.raises(ValueError, match='direction="curl" with analytic normals needs octave frequencies'):
        pw.displace(mesh, direction="curl", device="cpu")
    result = pw.displace(mesh, direction="curl", normals="geometric", device="cpu")
    assert np.isfinite(result.normals).all() and np.isfinite(result.vertices).all()


def test_a_mesh_far_from_the_origin_for_its_size_is_warned_about():
    # float32 rounds a coordinate of 1e6 by up to 0.06: most of an edge of this 0.1-edge sphere, so
    # its normals and noise would be uneven without a word. Near the origin, or at 1e3, nothing is said.
    for offset, expected in ((0.0, False), (1e3, False), (1e6, True)):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            pw.displace((VERTICES + offset, FACES), device="cpu")
        messages = [str(w.message) for w in caught if issubclass(w.category, pw.PrecisionWarning)]
        assert bool(messages) == expected, (offset, messages)
    assert "coordinates reach 1e+06" in messages[0] and "translate the mesh near the origin" in messages[0]


def test_the_cli_says_so_in_one_line_when_float32_does_not_resolve_the_mesh(tmp_path, capsys):
    src, out = tmp_path / "far.obj", tmp_path / "out.obj"
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in (VERTICES + [3e6, 5e6, 100.0]).tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in FACES.tolist()]
    src.write_text("\n".join(lines) + "\n")
    assert main(["displace", str(src), str(out), "--device", "cpu", "-q"]) == 0
    err = capsys.readouterr().err
    warned = [line for line in err.splitlines() if "float32 does not resolve this mesh" in line]
    assert len(warned) == 1 and warned[0].startswith("perlin-warp: warning:") and "Warning:" not in err


def test_meshes_past_int32_indices_are_refused_before_any_work(monkeypatch):
    from perlin_warp import surface

    # the real limits: Warp's arrays hold under 2^31 entries, and the radix sorts take 2 per vertex and,
    # where corner lists are built, 2 per triangle corner (6 per triangle)
    assert surface.MAX_ENTRIES == 2**31 - 1
    assert surface.MAX_TRIANGLES == (2**31 - 1) // 6 and surface.MAX_VERTICES == (2**31 - 1) // 2
    # a mesh that large does not fit this machine's tests: lower the limits to see them applied
    monkeypatch.setattr(surface, "MAX_ENTRIES", 1100)
    monkeypatch.setattr(surface, "MAX_TRIANGLES", 1000)
    monkeypatch.setattr(surface, "MAX_VERTICES", 500)
    assert len(FACES) == 1280 and len(VERTICES) == 642
    with pytest.raises(ValueError, match="has 642 vertices: at most 500"):
        pw.prepare((VERTICES, FACES), device="cpu")
    monkeypatch.setattr(surface, "MAX_VERTICES", 10_000)
    with pytest.raises(ValueError, match="has 1,280 triangles: at most 1,100 [(]Warp's arrays.* split it"):
        pw.prepare((VERTICES, FACES), device="cpu")
    with pytest.raises(ValueError, match="has 1,280 triangles: at most 1,000 with corner lists"):
        pw.prepare((VERTICES, FACES), crease_angle=30, device="cpu")
    monkeypatch.setattr(surface, "MAX_ENTRIES", 10_000)
    assert pw.prepare((VERTICES, FACES), device="cpu").n_triangles == 1280  # the CPU without corner lists
    few = FACES[:200]
    with pytest.raises(ValueError, match="subdividing 200 triangles 2 times makes 3,200: at most 1,000 .* subdivide"):
        pw.prepare((VERTICES, few), subdivide=2, device="cpu")
    assert pw.prepare((VERTICES, few), subdivide=1, device="cpu").n_triangles == 800
    # target_edge_length asks for 2 levels here (0.06 against edges of ~0.2) but stops at the limit
    assert pw.prepare((VERTICES, few), target_edge_length=0.06, device="cpu").n_triangles == 800
    assert pw.prepare((VERTICES, few), target_edge_length=0.06, max_triangles=10**9, device="cpu").n_triangles == 800


def test_the_precision_warning_points_at_the_callers_line():
    # not at a line inside perlin_warp, whichever entry point was called
    for call in (pw.prepare, pw.displace, pw.bump):
        with pytest.warns(pw.PrecisionWarning) as caught:
            call((VERTICES + 1e6, FACES), device="cpu")
        assert [w.filename for w in caught if issubclass(w.category, pw.PrecisionWarning)] == [__file__]


def test_a_warp_octave_count_counts_only_when_the_noise_is_warped():
    points = np.zeros((2, 3))
    unwarped = pw.Noise(frequency=1e15, octaves=2, warp_octaves=12)  # warp = 0: no warp field evaluated
    assert np.isfinite(pw.sample(points, unwarped, hessian=True, device="cpu")[2]).all()
    with pytest.raises(ValueError, match=r"spans 1e\+15 .. 2.05e\+18"):
        pw.sample(points, pw.Noise(frequency=1e15, octaves=2, warp=0.5, warp_octaves=12), hessian=True, device="cpu")


def test_the_curl_refusal_names_geometric_normals_as_the_way_out():
    with pytest.raises(ValueError, match='or use normals="geometric"'):
        pw.displace((VERTICES * 2.0**90, FACES), direction="curl", device="cpu")


@pytest.mark.parametrize("scale, offset", [(1e39, 0.0), (1e-45, 0.0), (1e300, 0.0), (1.0, 1e6)],
                         ids=["past-float32", "under-float32", "1e300", "1e6-away"])
def test_vertex_normals_of_any_finite_float64_mesh(scale, offset):
    # vertex_normals() is scale-free: float64 meshes past float32's range, or far from the origin, had come
    # back with (0, 0, 1) everywhere (and an overflow warning) or with float32's rounding.
    vertices, faces = icosphere(2)
    reference = vertices / np.linalg.norm(vertices, axis=1)[:, None]  # a sphere's normals, independently
    normals = pw.vertex_normals(vertices * scale + offset, faces, device="cpu")
    assert np.abs(normals - reference).max() < 0.05  # (area-weighted: within 0.02 of radial on this sphere)
    np.testing.assert_allclose(normals, pw.vertex_normals(vertices, faces, device="cpu"), atol=1e-6)


def test_a_mesh_too_large_for_the_default_noise_says_so():
    # (It was refused with an error about a Noise.frequency the caller never gave.)
    with pytest.raises(ValueError, match=r"the mesh is too large for the default noise in float32 \(diagonal 3.46e\+38"):
        pw.displace((VERTICES * 1e38, FACES), device="cpu")
