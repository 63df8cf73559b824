"""Host input narrowed and checked on the device (CUDA's path; run on every device here): same bits, same errors."""

import re

import numpy as np
import pytest
import trimesh
import warp as wp
from meshes_for_tests import icosphere

import perlin_warp as pw
from perlin_warp import meshes
from perlin_warp.meshes import read_mesh, upload_checked

# The test meshes hold float64 values beyond float32's range on purpose (numpy warns when it narrows them).
pytestmark = pytest.mark.filterwarnings("ignore:overflow encountered in cast:RuntimeWarning")


def _sphere(float_type, int_type):
    vertices, faces = icosphere(3)
    # Values that float32 rounds (to nearest, ties to even) and that an int32 holds.
    vertices = vertices * 1.000000123 + 1e-9
    # Values at float32's edges: -0.0, subnormal, a tie (1 + 2**-24 rounds to even: 1), beyond its range.
    vertices[:4, 0] = [-0.0, 1e-40, 1.0 + 2.0**-24, 1.0 + 3 * 2.0**-24]
    if float_type == np.float64:  # finite float64 beyond float32's range: infinite once narrowed, as numpy's
        vertices[4:6, 0] = [3.5e38, -1e39]
    return vertices.astype(float_type), faces.astype(int_type)


@pytest.mark.parametrize("float_type", [np.float64, np.float32])
@pytest.mark.parametrize("int_type", [np.int64, np.int32])
def test_narrowed_on_the_device_bit_for_bit_as_numpy_narrows(device, float_type, int_type):
    vertices, faces = _sphere(float_type, int_type)
    info = read_mesh((vertices, faces), check_values=False)
    assert not info.values_checked
    points, triangles = upload_checked(info, wp.get_device(device))
    assert info.values_checked
    np.testing.assert_array_equal(points.numpy().view(np.uint32), vertices.astype(np.float32).view(np.uint32))
    np.testing.assert_array_equal(triangles.numpy(), faces.astype(np.int32))
    # From now on our own checked copy: a later change to the caller's faces reaches nothing prepared.
    assert info.triangles is triangles
    faces[0, 0] = 10**9
    assert meshes.own_triangles(info, wp.get_device(device)).numpy()[0, 0] != 10**9


def _broken(kind, float_type=np.float64):
    vertices, faces = _sphere(float_type, np.int64)
    if kind == "nan":
        vertices[7, 1] = np.nan
    elif kind == "inf":
        vertices[3, 2] = -np.inf
    elif kind == "too large":
        faces[5, 2] = len(vertices)
    elif kind == "negative":
        faces[9, 0] = -1
    elif kind == "beyond int32":
        faces[2, 1] = 2**40  # narrowed to int32 it would be 0, in range: it must be caught before
    return vertices, faces


@pytest.mark.parametrize("kind", ["nan", "inf", "too large", "negative", "beyond int32"])
@pytest.mark.parametrize("int_type", [np.int64, np.int32])
@pytest.mark.parametrize("float_type", [np.float64, np.float32])
def test_bad_values_raise_the_host_checks_message(device, kind, int_type, float_type):
    vertices, faces = _broken(kind, float_type)
    if int_type == np.int32 and kind == "beyond int32":
        pytest.skip("an int32 array cannot hold it")
    faces = faces.astype(int_type)
    with pytest.raises(ValueError) as on_host:
        read_mesh((vertices, faces))
    info = read_mesh((vertices, faces), check_values=False)
    with pytest.raises(ValueError) as on_device:
        upload_checked(info, wp.get_device(device))
    assert str(on_device.value) == str(on_host.value)
    with pytest.raises(ValueError, match=re.escape(str(on_host.value))):
        pw.prepare((vertices, faces), device=device)


def test_other_types_take_the_host_path(device):
    vertices, faces = icosphere(3)
    info = read_mesh((vertices.astype(np.float16), faces.astype(np.int16)), check_values=False)
    points, triangles = upload_checked(info, wp.get_device(device))
    np.testing.assert_array_equal(points.numpy(), vertices.astype(np.float16).astype(np.float32))
    np.testing.assert_array_equal(triangles.numpy(), faces)
    assert info.triangles.dtype == np.int32  # checked and narrowed on the host


def test_a_trimesh_with_cached_normals_is_checked_when_read():
    # Its cached normals are compared with trimesh's estimate at once: that needs sound values.
    vertices, faces = _sphere(np.float64, np.int64)
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    _ = mesh.vertex_normals
    assert read_mesh(mesh, check_values=False).values_checked
    assert not read_mesh(trimesh.Trimesh(vertices, faces, process=False), check_values=False).values_checked


@pytest.mark.skipif(not wp.is_cuda_available(), reason="no CUDA device here")
def test_cuda_prepares_the_same_mesh_from_either_check(monkeypatch):
    vertices, faces = _sphere(np.float64, np.int64)
    vertices[4:6, 0] = [0.25, -0.25]  # within float32's range: prepare() refuses the two beyond it, either way
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    noise = pw.Noise(frequency=2.0, octaves=3, seed=4)
    monkeypatch.setattr(meshes, "CHECK_ON_DEVICE", True)
    on_device = pw.displace(mesh, noise, amplitude=0.05, device="cuda:0")
    monkeypatch.setattr(meshes, "CHECK_ON_DEVICE", False)
    pw.prepare_cache.clear()  # (the setting is part of the reuse key too: prepared again either way)
    on_host = pw.displace(mesh, noise, amplitude=0.05, device="cuda:0")
    np.testing.assert_array_equal(np.asarray(on_device.vertices), np.asarray(on_host.vertices))
    np.testing.assert_array_equal(np.asarray(on_device.vertex_normals), np.asarray(on_host.vertex_normals))
    far, _ = _sphere(np.float64, np.int64)  # a vertex at -1e39: the kernels would meet an infinity
    for on_the_device in (True, False):
        monkeypatch.setattr(meshes, "CHECK_ON_DEVICE", on_the_device)
        with pytest.raises(ValueError, match="beyond float32's range"):
            pw.displace(trimesh.Trimesh(far, faces, process=False), noise, amplitude=0.05, device="cuda:0")


def test_a_trimesh_and_a_fortran_order_tuple_take_the_device_path(device):
    vertices, faces = _sphere(np.float64, np.int64)
    for mesh in (trimesh.Trimesh(vertices, faces, process=False), (np.asfortranarray(vertices), faces[::-1][::-1])):
        info = read_mesh(mesh, check_values=False)
        points, triangles = upload_checked(info, wp.get_device(device))
        np.testing.assert_array_equal(points.numpy().view(np.uint32), vertices.astype(np.float32).view(np.uint32))
        np.testing.assert_array_equal(triangles.numpy(), faces)
