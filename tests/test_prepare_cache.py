"""The kept preparation (perlin_warp.prepare_cache): same bytes as a fresh one, never stale, never aliased."""

import gc
import threading
import warnings
import weakref

import numpy as np
import pytest
import trimesh
import warp as wp

import perlin_warp as pw
from perlin_warp import prepare_cache, surface
from perlin_warp.surface import PrecisionWarning

from meshes_for_tests import icosphere, uv_seamed_sphere


def seamed():
    v, f, _ = uv_seamed_sphere()  # coincident vertices along its seam: the weld matters
    return v, f

NOISE = pw.Noise(frequency=3.0, octaves=3, seed=4)
OTHER_NOISE = pw.Noise(frequency=5.0, octaves=2, seed=9)


@pytest.fixture(autouse=True)
def nothing_kept():
    prepare_cache.clear()
    yield
    prepare_cache.clear()


@pytest.fixture
def count_preparations(monkeypatch):
    """A list that grows by one each time a mesh is really prepared (not reused)."""
    calls = []
    real = surface.prepare_read

    def counting(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(surface, "prepare_read", counting)
    return calls


def _fresh(mesh, noise, device="cpu", **kwargs):
    """The result with nothing kept before or after (the reference)."""
    prepare_cache.clear()
    out = pw.displace(mesh, noise, device=device, **kwargs)
    prepare_cache.clear()
    return out


def _same(a, b):
    for x, y in zip(a, b):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_a_repeated_call_reuses_the_preparation_and_gives_the_same_bytes(count_preparations, device):
    v, f = icosphere(4)
    reference = [_fresh((v, f), noise, device) for noise in (NOISE, OTHER_NOISE, NOISE)]
    count_preparations.clear()
    results = [pw.displace((v, f), noise, device=device) for noise in (NOISE, OTHER_NOISE, NOISE)]
    assert len(count_preparations) == 1
    for got, want in zip(results, reference):
        _same(got, want)


@pytest.mark.parametrize("normals", ["analytic", "geometric"])
def test_bump_and_both_normal_modes_match_a_fresh_preparation(normals):
    v, f = seamed()
    want_displaced = _fresh((v, f), NOISE, normals=normals)
    prepare_cache.clear()
    want_bumped = pw.bump((v, f), NOISE, normals=normals, device="cpu")
    for _ in range(2):  # the second round reuses everything the first kept
        _same(pw.displace((v, f), NOISE, normals=normals, device="cpu"), want_displaced)
        _same(pw.bump((v, f), NOISE, normals=normals, device="cpu"), want_bumped)


def test_a_trimesh_is_reused_and_its_result_matches(count_preparations, device):
    v, f = icosphere(4)
    mesh = trimesh.Trimesh(v, f, process=False)
    want = _fresh(mesh, NOISE, device)
    count_preparations.clear()
    got = [pw.displace(mesh, NOISE, device=device) for _ in range(2)]
    assert len(count_preparations) == 1
    for g in got:
        np.testing.assert_array_equal(g.vertices, want.vertices)
        np.testing.assert_array_equal(g.vertex_normals, want.vertex_normals)


def test_changing_the_arrays_in_place_prepares_again(count_preparations):
    v, f = icosphere(4)
    v = v.copy()
    pw.displace((v, f), NOISE, device="cpu")
    v[:5] *= 1.3  # the same array object, new content
    got = pw.displace((v, f), NOISE, device="cpu")
    assert len(count_preparations) == 2
    _same(got, _fresh((v.copy(), f), NOISE))


def test_equal_content_after_the_kept_input_changed_uses_our_own_copies():
    # Prepared from `v`; then `v` changes in place and an equal copy of the old content comes:
    # the kept arrays must be our own, not views of `v`.
    v, f = icosphere(4)
    v = v.astype(np.float32)  # float32 input is the case that could be viewed instead of copied
    original = v.copy()
    want = _fresh((original.copy(), f), NOISE)
    pw.displace((v, f), NOISE, device="cpu")
    v[:] = 0.5 * v[::-1]
    _same(pw.displace((original, f), NOISE, device="cpu"), want)


def test_changing_a_result_does_not_change_the_next_one():
    v, f = icosphere(4)
    first = pw.displace((v, f), NOISE, device="cpu")
    want = [np.array(a, copy=True) for a in first]
    for array in (first.vertices, first.normals, first.height):  # (its faces are the caller's own)
        array[...] = 7
    _same(pw.displace((v, f), NOISE, device="cpu"), want)


@pytest.mark.parametrize(
    "change",
    [dict(weld=False), dict(weighting="angle"), dict(normals_given=True), dict(mask=True), dict(faces_flipped=True)],
    ids=lambda c: next(iter(c)),
)
def test_other_options_or_inputs_are_not_served_the_kept_preparation(change, count_preparations):
    v, f = seamed()
    pw.displace((v, f), NOISE, device="cpu")
    kwargs, mesh = {}, (v, f)
    if "weld" in change or "weighting" in change:
        kwargs = change
    elif "normals_given" in change:
        mesh = (v, f, v / np.linalg.norm(v, axis=1, keepdims=True))
    elif "mask" in change:
        kwargs = dict(mask=np.linspace(0.0, 1.0, len(v)))
    else:
        mesh = (v, f[:, ::-1].copy())
    got = pw.displace(mesh, NOISE, device="cpu", **kwargs)
    assert len(count_preparations) == 2
    _same(got, _fresh(mesh, NOISE, **kwargs))


def test_the_same_mask_is_reused_and_a_changed_one_is_not(count_preparations):
    v, f = icosphere(4)
    mask = np.linspace(0.0, 1.0, len(v))
    first = pw.displace((v, f), NOISE, device="cpu", mask=mask)
    _same(pw.displace((v, f), NOISE, device="cpu", mask=mask.copy()), first)
    assert len(count_preparations) == 1
    mask[0] = 0.25
    _same(pw.displace((v, f), NOISE, device="cpu", mask=mask), _fresh((v, f), NOISE, mask=mask))
    assert len(count_preparations) == 3  # the changed mask, and the reference


def test_subdivided_creased_and_warp_meshes_are_not_kept():
    v, f = icosphere(2)
    pw.displace((v, f), NOISE, device="cpu", subdivide=1)
    pw.displace((v, f), NOISE, device="cpu", crease_angle=30.0)
    points = wp.array(v.astype(np.float32), dtype=wp.vec3, device="cpu")
    triangles = wp.array(f.astype(np.int32), dtype=wp.vec3i, device="cpu")
    pw.displace((points, triangles), NOISE)
    assert prepare_cache.kept_bytes() == 0


def test_max_bytes_zero_keeps_nothing(monkeypatch, count_preparations):
    monkeypatch.setattr(prepare_cache, "max_bytes", 0)
    v, f = icosphere(3)
    for _ in range(2):
        pw.displace((v, f), NOISE, device="cpu")
    assert prepare_cache.kept_bytes() == 0
    assert len(count_preparations) == 2


def test_the_kept_curvature_is_counted_and_clear_lets_it_go():
    v, f = icosphere(4)
    pw.displace((v, f), NOISE, device="cpu", normals="geometric")
    without_curvature = prepare_cache.kept_bytes()
    pw.displace((v, f), NOISE, device="cpu")  # analytic normals along the normals: the curvature, kept
    assert prepare_cache.kept_bytes() == without_curvature + 12 * len(v)
    prepare_cache.clear()
    assert prepare_cache.kept_bytes() == 0


def test_the_callers_mesh_is_not_kept_alive():
    v, f = icosphere(3)
    mesh = trimesh.Trimesh(v, f, process=False)
    alive = weakref.ref(mesh)
    pw.displace(mesh, NOISE, device="cpu")
    assert prepare_cache.kept_bytes() > 0
    del mesh
    gc.collect()
    assert alive() is None


def test_a_reused_preparation_warns_as_a_fresh_one_does():
    v, f = icosphere(3)
    far = (v * 1e-3 + 1.0e4, f)  # float32 cannot resolve these edges
    for _ in range(2):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            pw.displace(far, NOISE, device="cpu")
        assert [w.category for w in caught if issubclass(w.category, PrecisionWarning)] == [PrecisionWarning]


def test_bad_input_is_refused_even_after_a_good_call():
    v, f = icosphere(3)
    pw.displace((v, f), NOISE, device="cpu")
    bad = v.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="finite"):
        pw.displace((bad, f), NOISE, device="cpu")
    far_index = f.copy()
    far_index[0, 0] = len(v)
    with pytest.raises(ValueError, match="refer to vertex"):
        pw.displace((v, far_index), NOISE, device="cpu")


def test_threads_on_two_meshes_get_what_each_gets_alone():
    meshes = [icosphere(4), seamed()]
    want = [_fresh(m, NOISE) for m in meshes]
    results, errors = {}, []

    def work(k):
        try:
            results[k] = [pw.displace(meshes[k % 2], NOISE, device="cpu") for _ in range(3)]
        except Exception as e:  # reported below
            errors.append(e)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    for k, got in results.items():
        for g in got:
            _same(g, want[k % 2])


def test_a_pyvista_mesh_changed_in_place_is_prepared_again(count_preparations):
    pv = pytest.importorskip("pyvista")
    v, f = icosphere(4)
    mesh = pv.PolyData(v, np.hstack([np.full((len(f), 1), 3), f]).ravel())
    first = pw.displace(mesh, NOISE, device="cpu")
    again = pw.displace(mesh, NOISE, device="cpu")
    assert len(count_preparations) == 1
    np.testing.assert_array_equal(again.points, first.points)
    np.testing.assert_array_equal(again.point_data["Normals"], first.point_data["Normals"])
    mesh.points[:3] *= 1.5  # through pyvista's own view of the points
    got = pw.displace(mesh, NOISE, device="cpu")
    assert len(count_preparations) == 2
    want = _fresh(mesh.copy(), NOISE)
    np.testing.assert_array_equal(got.points, want.points)
    np.testing.assert_array_equal(got.point_data["Normals"], want.point_data["Normals"])


@pytest.mark.parametrize("mask", [(x for x in range(3)), [[0.5], [0.5, 0.5]], {}], ids=["generator", "ragged", "dict"])
def test_bad_masks_get_the_masks_own_message_after_a_good_call(mask):
    v, f = icosphere(3)
    pw.displace((v, f), NOISE, device="cpu", mask=np.ones(len(v)))
    with pytest.raises(ValueError, match="mask must be one number per vertex"):
        pw.displace((v, f), NOISE, device="cpu", mask=mask)


def test_a_mask_of_python_numbers_works_as_without_reuse():
    from fractions import Fraction

    v, f = icosphere(3)
    mask = np.array([Fraction(1, 2)] * len(v), dtype=object)  # not hashed as bytes: prepared each call
    want = _fresh((v, f), NOISE, mask=np.full(len(v), 0.5))
    for _ in range(2):
        _same(pw.displace((v, f), NOISE, device="cpu", mask=mask), want)


def test_max_triangles_is_checked_always_but_read_only_with_target_edge_length(count_preparations):
    v, f = icosphere(3)
    first = pw.displace((v, f), NOISE, device="cpu", max_triangles=3)  # checked, but no target_edge_length uses it
    _same(pw.displace((v, f), NOISE, device="cpu", max_triangles=10), first)
    assert len(count_preparations) == 1
    edge = pw.prepare((v, f), device="cpu").mean_edge_length
    unlimited = pw.displace((v, f), NOISE, device="cpu", target_edge_length=10 * edge, max_triangles=float("inf"))
    _same(unlimited, first)  # already fine enough: no subdivision


def test_a_changed_scatter_setting_prepares_again(monkeypatch, count_preparations):
    from perlin_warp import _launch

    v, f = icosphere(6)  # enough faces for two scatter chunks
    pw.displace((v, f), NOISE, device="cpu")
    monkeypatch.setattr(_launch, "MAX_SCATTER_THREADS", 1)  # other chunks, other rounding
    got = pw.displace((v, f), NOISE, device="cpu")
    assert len(count_preparations) == 2
    _same(got, _fresh((v, f), NOISE))


def test_what_a_call_adds_stays_within_max_bytes(monkeypatch):
    v, f = icosphere(4)
    pw.displace((v, f), NOISE, device="cpu", normals="geometric")
    # Room for the mesh, not for its curvature (12 bytes a vertex) too.
    monkeypatch.setattr(prepare_cache, "max_bytes", prepare_cache.kept_bytes() + 6 * len(v))
    pw.displace((v, f), NOISE, device="cpu")
    assert prepare_cache.kept_bytes() == 0


def test_release_pooled_memory_lets_the_kept_preparation_go():
    v, f = icosphere(4)
    pw.displace((v, f), NOISE, device="cpu")
    assert prepare_cache.kept_bytes() > 0
    pw.release_pooled_memory()
    assert prepare_cache.kept_bytes() == 0


@pytest.mark.parametrize("options", [
    dict(direction="z"), dict(direction="vector"), dict(direction="curl"), dict(normals="geometric", weighting="angle"),
    dict(midlevel=0.25, antialias=False), dict(mask="ramp"), dict(weld=False),
], ids=lambda o: ",".join(o))
def test_every_kind_of_call_gets_the_bytes_of_a_fresh_preparation(options):
    v, f = seamed()
    options = dict(options)
    if options.get("mask") == "ramp":
        options["mask"] = (v[:, 2] - v[:, 2].min()) / np.ptp(v[:, 2])
    for function in (pw.displace, pw.bump):
        want = []
        for noise in (NOISE, OTHER_NOISE):
            prepare_cache.clear()
            want.append(function((v, f), noise, device="cpu", **options))  # each from a fresh preparation
        prepare_cache.clear()
        function((v, f), OTHER_NOISE, device="cpu", **options)  # kept, with whatever it computed
        for noise, expected in zip((NOISE, OTHER_NOISE), want):
            _same(function((v, f), noise, device="cpu", **options), expected)


def test_only_a_call_that_computed_something_new_publishes_it(monkeypatch, device):
    """A reused call whose curvature is already kept neither waits on the CUDA stream nor republishes."""
    waits = []
    real_wait = prepare_cache._wait_for_stream
    monkeypatch.setattr(prepare_cache, "_wait_for_stream", lambda d: (waits.append(d), real_wait(d)))
    v, f = icosphere(3)
    pw.displace((v, f), NOISE, device=device)  # prepares, then computes and publishes the curvature
    (kept_after_first,) = prepare_cache._kept.values()
    assert kept_after_first._shape is not None
    published_waits = len(waits)
    for noise in (OTHER_NOISE, NOISE):
        pw.displace((v, f), noise, device=device)
    assert list(prepare_cache._kept.values()) == [kept_after_first]  # not replaced by an equal copy
    assert published_waits == 1 and len(waits) == 1  # the first call's curvature; none after


@pytest.mark.parametrize("value", ["x", None, -1, float("nan"), True])
def test_a_bad_max_bytes_is_named_when_it_is_read(monkeypatch, value):
    monkeypatch.setattr(pw.prepare_cache, "max_bytes", value)
    v, f = icosphere(1)
    with pytest.raises(ValueError, match=r"prepare_cache.max_bytes = .* is invalid: must be a number of bytes >= 0"):
        pw.displace((v, f), NOISE, device="cpu")


def test_calls_alternating_between_meshes_reuse_each_ones_preparation(count_preparations):
    meshes = [icosphere(3), seamed(), icosphere(4)]
    want = [_fresh(m, NOISE) for m in meshes]
    count_preparations.clear()
    for _ in range(3):
        for mesh, expected in zip(meshes, want):
            _same(pw.displace(mesh, NOISE, device="cpu"), expected)
    assert len(count_preparations) == 3 and prepare_cache.kept_count() == 3


def test_the_least_recently_used_preparation_goes_first(monkeypatch, count_preparations):
    monkeypatch.setattr(prepare_cache, "max_entries", 2)
    a, b, c = icosphere(2), icosphere(3), seamed()
    for mesh in (a, b, a, c):  # c's preparation pushes out b's (a was used after it)
        pw.displace(mesh, NOISE, device="cpu")
    assert len(count_preparations) == 3
    pw.displace(a, NOISE, device="cpu")
    assert len(count_preparations) == 3
    pw.displace(b, NOISE, device="cpu")
    assert len(count_preparations) == 4 and prepare_cache.kept_count() == 2


def test_max_entries_one_keeps_one_preparation_at_a_time(monkeypatch, count_preparations):
    monkeypatch.setattr(prepare_cache, "max_entries", 1)
    a, b = icosphere(3), seamed()
    for mesh in (a, b, a, a):
        pw.displace(mesh, NOISE, device="cpu")
    assert len(count_preparations) == 3 and prepare_cache.kept_count() == 1


def test_the_kept_preparations_stay_within_max_bytes_in_all(monkeypatch):
    small, large = icosphere(3), icosphere(5)
    pw.displace(large, NOISE, device="cpu", normals="geometric")
    large_bytes = prepare_cache.kept_bytes()
    prepare_cache.clear()
    pw.displace(small, NOISE, device="cpu", normals="geometric")
    small_bytes = prepare_cache.kept_bytes()
    # Room for the large one, not for both: making it drops the small one first.
    monkeypatch.setattr(prepare_cache, "max_bytes", large_bytes + small_bytes // 2)
    pw.displace(large, NOISE, device="cpu", normals="geometric")
    assert prepare_cache.kept_count() == 1 and prepare_cache.kept_bytes() == large_bytes
    # Its curvature (12 bytes a vertex) does not fit beside it: the large one goes, none is kept.
    pw.displace(large, NOISE, device="cpu")
    assert prepare_cache.kept_bytes() == 0


@pytest.mark.parametrize("value", ["x", None, -1, 2.0, True])
def test_a_bad_max_entries_is_named_when_it_is_read(monkeypatch, value):
    monkeypatch.setattr(pw.prepare_cache, "max_entries", value)
    v, f = icosphere(1)
    with pytest.raises(ValueError, match=r"prepare_cache.max_entries = .* is invalid: must be a whole number >= 0"):
        pw.displace((v, f), NOISE, device="cpu")


def test_max_entries_zero_keeps_nothing(monkeypatch, count_preparations):
    monkeypatch.setattr(prepare_cache, "max_entries", 0)
    v, f = icosphere(3)
    for _ in range(2):
        pw.displace((v, f), NOISE, device="cpu")
    assert prepare_cache.kept_bytes() == 0 and len(count_preparations) == 2
