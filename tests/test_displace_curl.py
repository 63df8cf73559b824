"""displace(direction="curl"): offsets are the curl noise, normals cof(I + A J) n, exact."""

import numpy as np
import pytest
from map_normals import angles_deg, difference_normals
from meshes_for_tests import grid_plane, icosphere

from perlin_warp import Noise, bump, curl, displace

NOISE = Noise(frequency=0.8, octaves=2, seed=6)


def test_offsets_are_the_curl_and_normals_its_cofactor(device):
    vertices, faces = icosphere(3)
    A, mid = 0.15, 0.1
    out = displace((vertices, faces, vertices), NOISE, amplitude=A, midlevel=mid, direction="curl", antialias=False, device=device)
    v, jacobians = curl(vertices, NOISE, device=device)
    offsets = A * (v.astype(np.float64) - mid)
    np.testing.assert_allclose(out.vertices - vertices, offsets, rtol=0, atol=1e-6)
    np.testing.assert_allclose(out.height, (offsets * vertices).sum(axis=1), rtol=0, atol=1e-6)
    # n' ~ cof(J) n = det(J) J^-T n with J = I + A dv/dx.
    J = np.eye(3) + A * jacobians.astype(np.float64)
    cofactor = np.linalg.det(J)[:, None, None] * np.linalg.inv(J).transpose(0, 2, 1)
    expected = np.einsum("nij,nj->ni", cofactor, vertices)
    assert angles_deg(out.normals, expected).max() < 1e-4
    assert np.abs(out.vertices - vertices).max() > 0.05  # a real displacement


def test_normals_match_finite_differences_of_the_map(device):
    vertices, faces = grid_plane(24)
    # The curl's Jacobian is the potential's Hessian: A = 0.05 keeps det(I + A J) > 0 (no fold) here.
    A, eps = 0.05, 1e-4
    out = displace((vertices, faces), NOISE, amplitude=A, direction="curl", antialias=False, device=device)

    def F(p):
        return displace((p, faces), NOISE, amplitude=A, direction="curl", antialias=False, device=device).vertices

    assert np.percentile(angles_deg(out.normals, difference_normals(F, vertices, eps)), 99) < 0.1


def test_geometric_normals_converge_to_the_analytic_ones(device):
    errors = []
    for level in (2, 3, 4):
        vertices, faces = icosphere(level)
        kwargs = dict(amplitude=0.05, direction="curl", antialias=False, device=device)
        analytic = displace((vertices, faces, vertices), Noise(frequency=1.0, seed=9), **kwargs)
        geometric = displace((vertices, faces, vertices), Noise(frequency=1.0, seed=9), normals="geometric", **kwargs)
        np.testing.assert_array_equal(analytic.vertices, geometric.vertices)
        errors.append(np.median(angles_deg(analytic.normals, geometric.normals)))
    assert all(b < 0.6 * a for a, b in zip(errors, errors[1:])), errors


def test_bump_along_the_curl_keeps_positions(device):
    vertices, faces = icosphere(2)
    bumped = bump((vertices, faces), NOISE, amplitude=0.1, direction="curl", device=device)
    displaced = displace((vertices, faces), NOISE, amplitude=0.1, direction="curl", device=device)
    np.testing.assert_array_equal(bumped.vertices, vertices)
    np.testing.assert_array_equal(bumped.normals, displaced.normals)


@pytest.mark.parametrize("noise", [Noise(frequency=0.8, basis="simplex", seed=1, fractal="erosion", octaves=2, warp=0.3)], ids=repr)
def test_every_noise_option_displaces_along_its_curl(device, noise):
    vertices, faces = icosphere(2)
    out = displace((vertices, faces, vertices), noise, amplitude=0.1, direction="curl", antialias=False, device=device)
    v = curl(vertices, noise, jacobian=False, device=device)
    np.testing.assert_allclose(out.vertices - vertices, 0.1 * v.astype(np.float64), rtol=0, atol=1e-6 * np.abs(v).max())


def test_curl_is_a_known_direction():
    vertices, faces = grid_plane(4)
    with pytest.raises(ValueError, match="'vector', 'curl' or a 3-vector"):
        displace((vertices, faces), NOISE, direction="swirl", device="cpu")
