"""displace(..., out=) / bump(..., out=): results written into an earlier result's arrays, as if fresh."""

import numpy as np
import pytest
import warp as wp
from meshes_for_tests import icosphere

from perlin_warp import Noise, bump, displace, prepare

FRAME_1 = Noise(frequency=1.7, octaves=4, seed=11)
FRAME_2 = Noise(frequency=1.7, octaves=4, seed=11, offset=(0.3, -0.2, 0.9))


def _warp_sphere(device, level=3):
    vertices, faces = icosphere(level)
    return wp.array(vertices, dtype=wp.vec3, device=device), wp.array(faces.astype(np.int32), dtype=wp.vec3i, device=device)


def _assert_same(got, want):
    for name in ("vertices", "normals", "height"):
        np.testing.assert_array_equal(getattr(got, name).numpy(), getattr(want, name).numpy(), err_msg=name)


@pytest.mark.parametrize("operation", [displace, bump])
@pytest.mark.parametrize(
    "options",
    [{}, {"normals": "geometric"}, {"direction": "z"}, {"direction": "vector"}, {"direction": "vector", "normals": "geometric"}],
)
def test_out_gives_the_fresh_result_in_the_same_arrays(device, operation, options):
    prepared = prepare(_warp_sphere(device))
    out = operation(prepared, FRAME_1, amplitude=0.1, **options)
    pointers = [a.ptr for a in (out.vertices, out.normals, out.height)]
    # A second frame into the first frame's arrays equals a fresh second frame.
    again = operation(prepared, FRAME_2, amplitude=0.1, out=out, **options)
    assert [a.ptr for a in (again.vertices, again.normals, again.height)] == pointers
    _assert_same(again, operation(prepared, FRAME_2, amplitude=0.1, **options))
    # and going back to the first frame reproduces it.
    _assert_same(operation(prepared, FRAME_1, amplitude=0.1, out=again, **options), operation(prepared, FRAME_1, amplitude=0.1, **options))


def test_out_works_from_raw_arrays_and_across_kinds_of_call(device):
    mesh = _warp_sphere(device)
    out = displace(mesh, FRAME_1, amplitude=0.1)
    # bump into a displace result (same mesh, same size) is allowed: only the arrays matter.
    bumped = bump(mesh, FRAME_2, amplitude=0.1, out=out)
    np.testing.assert_array_equal(bumped.vertices.numpy(), mesh[0].numpy())
    _assert_same(bumped, bump(mesh, FRAME_2, amplitude=0.1))


def test_out_is_refused_for_host_meshes():
    vertices, faces = icosphere(2)
    out = displace(_warp_sphere("cpu", 2), FRAME_1, amplitude=0.1)
    with pytest.raises(ValueError, match="host meshes always get new arrays"):
        displace((vertices, faces), FRAME_1, amplitude=0.1, device="cpu", out=out)


def test_out_must_fit_the_mesh():
    mesh = _warp_sphere("cpu", 2)
    good = displace(mesh, FRAME_1, amplitude=0.1)
    other_size = displace(_warp_sphere("cpu", 1), FRAME_1, amplitude=0.1)
    with pytest.raises(ValueError, match=r"out.vertices is invalid: .*shape \(162,\)"):
        displace(mesh, FRAME_1, out=other_size)
    with pytest.raises(ValueError, match="out.height is invalid"):
        displace(mesh, FRAME_1, out=good._replace(height=wp.empty(162, dtype=wp.float64, device="cpu")))
    with pytest.raises(ValueError, match="out.normals is invalid"):
        displace(mesh, FRAME_1, out=good._replace(normals=good.normals.numpy()))
    with pytest.raises(ValueError, match="DisplacedMesh of an earlier call"):
        displace(mesh, FRAME_1, out=(good.vertices, good.faces, good.normals, good.height))
    with pytest.raises(ValueError, match="three separate arrays"):
        displace(mesh, FRAME_1, out=good._replace(normals=good.vertices))


def test_out_may_not_overwrite_the_input():
    mesh = _warp_sphere("cpu", 2)
    good = displace(mesh, FRAME_1, amplitude=0.1)
    before = mesh[0].numpy().copy()
    with pytest.raises(ValueError, match="out.vertices shares memory with the mesh"):
        displace(mesh, FRAME_1, out=good._replace(vertices=mesh[0]))
    # Chaining a result onto itself would read what it writes: refused too.
    with pytest.raises(ValueError, match="shares memory"):
        displace(good, FRAME_2, out=good)
    np.testing.assert_array_equal(mesh[0].numpy(), before)


@pytest.mark.skipif(not wp.is_cuda_available(), reason="needs a CUDA device to put out= on another device")
def test_out_on_another_device_is_refused():
    mesh = _warp_sphere("cpu", 2)
    on_cuda = displace(_warp_sphere("cuda:0", 2), FRAME_1, amplitude=0.1)
    with pytest.raises(ValueError, match="out.vertices is on cuda:0"):
        displace(mesh, FRAME_1, out=on_cuda)

