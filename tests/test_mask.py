"""Strength masks: the displacement scaled per vertex, normals exact with the mask's gradient, seams closed."""

import numpy as np
import pytest
import warp as wp
from map_normals import angles_deg, difference_normals
from meshes_for_tests import grid_plane, icosphere, uv_seamed_sphere

import perlin_warp as pw

NOISE = pw.Noise(frequency=1.1, octaves=3, seed=8)


def test_mask_of_ones_is_no_mask_and_zeros_keep_the_mesh(device):
    vertices, faces = icosphere(3)
    plain = pw.displace((vertices, faces), NOISE, amplitude=0.1, device=device)
    ones = pw.displace((vertices, faces), NOISE, amplitude=0.1, device=device, mask=np.ones(len(vertices)))
    np.testing.assert_allclose(ones.vertices, plain.vertices, atol=1e-7)
    np.testing.assert_allclose(ones.normals, plain.normals, atol=1e-6)
    zeros = pw.displace((vertices, faces), NOISE, amplitude=0.1, device=device, mask=np.zeros(len(vertices)))
    np.testing.assert_array_equal(zeros.vertices, vertices)
    np.testing.assert_array_equal(zeros.height, 0.0)
    base = pw.prepare((vertices, faces), device=device).normals.numpy()
    np.testing.assert_allclose(zeros.normals, base, atol=1e-6)


@pytest.mark.parametrize("direction", ["z", "normal"])
def test_height_field_normals_include_the_mask_gradient(device, direction):
    # z = A m(x, y) h(x, y, 0) over a plane: the exact normal is (-A d/dx (m h), -A d/dy (m h), 1), with
    # m = 0.4 + 0.15 x - 0.1 y linear (so the mesh's least-squares gradient of it is exact).
    vertices, faces = grid_plane(n=64, size=4.0)
    mask = 0.4 + 0.15 * vertices[:, 0] - 0.1 * vertices[:, 1]
    amplitude = 0.3
    out = pw.displace((vertices, faces), NOISE, amplitude=amplitude, direction=direction, device=device, mask=mask,
                      antialias=False)
    h, g = pw.sample(vertices, NOISE, device=device)
    h, g = h.astype(np.float64), g.astype(np.float64)
    grad_m = np.array([0.15, -0.1, 0.0])
    d = mask[:, None] * g + h[:, None] * grad_m  # gradient of m h
    expected = np.stack([-amplitude * d[:, 0], -amplitude * d[:, 1], np.ones(len(h))], axis=1)
    expected /= np.linalg.norm(expected, axis=1, keepdims=True)
    interior = (vertices[:, 0] > 0.1) & (vertices[:, 0] < 3.9) & (vertices[:, 1] > 0.1) & (vertices[:, 1] < 3.9)
    np.testing.assert_allclose(out.normals[interior], expected[interior], atol=2e-5)
    np.testing.assert_allclose(out.vertices[:, 2], amplitude * mask * h, atol=1e-6)


def test_vector_displacement_with_a_mask_matches_differences_of_the_map(device):
    # The map p -> p + A m(p) (h(p) - mid) per channel, with m linear in p, differentiated by
    # float64 central differences of displace() itself at shifted points (the mask shifts with them).
    vertices, faces = grid_plane(24)
    A, eps = 0.2, 1e-4

    def mask_at(p):
        return 0.5 + 0.25 * p[:, 0] - 0.1 * p[:, 1]

    def F(p):
        return pw.displace((p, faces), NOISE, amplitude=A, direction="vector", antialias=False, device=device,
                           mask=mask_at(p)).vertices

    out = pw.displace((vertices, faces), NOISE, amplitude=A, direction="vector", antialias=False, device=device,
                      mask=mask_at(vertices))
    reference = difference_normals(F, vertices, eps)
    angles = angles_deg(out.normals, reference)
    assert np.percentile(angles, 99) < 0.1
    # the mask matters: the unmasked normals are far from these
    plain = pw.displace((vertices, faces), NOISE, amplitude=A, direction="vector", antialias=False, device=device)
    off = angles_deg(plain.normals, reference)
    assert np.percentile(off, 50) > 1.0


def test_seams_stay_closed_whatever_each_side_was_painted(device):
    vertices, faces, _ = uv_seamed_sphere(rings=12, segments=24)
    mask = np.random.default_rng(2).random(len(vertices))  # seam copies get different values
    out = pw.displace((vertices, faces), NOISE, amplitude=0.1, device=device, mask=mask)
    rep = pw.prepare((vertices, faces), device=device).rep.numpy()
    np.testing.assert_array_equal(out.vertices, out.vertices[rep])
    np.testing.assert_array_equal(out.normals, out.normals[rep])


def test_mask_through_subdivision_and_per_call_masks(device):
    vertices, faces = icosphere(2)
    mask = 0.5 + 0.5 * vertices[:, 2]
    once = pw.displace((vertices, faces), NOISE, amplitude=0.1, device=device, mask=mask, subdivide=1)
    prepared = pw.prepare((vertices, faces), device=device, mask=mask, subdivide=1)
    np.testing.assert_array_equal(pw.displace(prepared, NOISE, amplitude=0.1).vertices, once.vertices)
    # the subdivided mask is the linear interpolation: on the sphere's new vertices, the mean of the edge ends
    fine = prepared.points.numpy()
    np.testing.assert_allclose(prepared.mask.numpy()[: len(vertices)], mask, atol=1e-6)
    assert prepared.mask.shape[0] == len(fine)
    # a per-call mask on a PreparedMesh has the prepared vertex count
    per_call = pw.displace(pw.prepare((vertices, faces), device=device, subdivide=1), NOISE, amplitude=0.1,
                           mask=prepared.mask.numpy())
    np.testing.assert_allclose(per_call.vertices, once.vertices, atol=1e-7)
    with pytest.raises(ValueError, match="one value per vertex"):
        pw.displace(prepared, NOISE, mask=mask)


def test_masks_on_warp_arrays_stay_on_the_device(device):
    vertices, faces = icosphere(2)
    mask = 0.5 + 0.5 * vertices[:, 0]
    host = pw.displace((vertices, faces), NOISE, amplitude=0.1, device=device, mask=mask)
    mesh = (wp.array(vertices, dtype=wp.vec3, device=device), wp.array(faces.astype(np.int32), dtype=wp.vec3i, device=device))
    on_device = pw.displace(mesh, NOISE, amplitude=0.1, mask=wp.array(mask.astype(np.float32), dtype=float, device=device))
    np.testing.assert_allclose(on_device.vertices.numpy(), host.vertices, atol=1e-6)
    np.testing.assert_allclose(on_device.normals.numpy(), host.normals, atol=1e-6)


@pytest.mark.parametrize(
    "mask, message",
    [
        (np.ones(5), "one value per vertex"),
        (np.full(42, np.nan), "NaN"),
        ("soft", "one number per vertex"),
        ((np.arange(42) % 7).astype("datetime64[D]"), "real numbers, one per vertex, got dtype datetime64"),
        (np.ones(42).astype("m8[s]"), "real numbers, one per vertex, got dtype timedelta64"),
        (np.array([None] * 42), r"42 missing value\(s\) \(None\)"),
        ([None] + [1.0] * 41, r"1 missing value\(s\) \(None\)"),
    ],
)
def test_bad_masks_are_one_clear_error(mask, message):
    vertices, faces = icosphere(1)
    with pytest.raises(ValueError, match=message):
        pw.displace((vertices, faces), NOISE, mask=mask, device="cpu")


def test_curl_displacement_with_a_mask_matches_differences_of_the_map(device):
    vertices, faces = grid_plane(20)
    # The curl's float32 positions make differences noisy (0.08 degrees at the 99th percentile even
    # without a mask, at this step): the mask must not add to that.
    A, eps = 0.1, 1e-3

    def mask_at(p):
        return 0.6 + 0.2 * p[:, 0] + 0.1 * p[:, 1]

    def F(p):
        return pw.displace((p, faces), NOISE, amplitude=A, direction="curl", antialias=False, device=device,
                           mask=mask_at(p)).vertices

    out = pw.displace((vertices, faces), NOISE, amplitude=A, direction="curl", antialias=False, device=device,
                      mask=mask_at(vertices))
    angles = angles_deg(out.normals, difference_normals(F, vertices, eps))
    assert np.percentile(angles, 50) < 0.03 and np.percentile(angles, 99) < 0.15
    zeros = pw.displace((vertices, faces), NOISE, amplitude=A, direction="curl", device=device,
                        mask=np.zeros(len(vertices)))
    np.testing.assert_array_equal(zeros.vertices, vertices)
