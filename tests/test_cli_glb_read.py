"""What trimesh's glTF reader got wrong in any GLB primitive, in-process: sparse accessors, quantised TEXCOORD_0,
texture coordinates lost in a merge without a word.

trimesh never applied an accessor's ``sparse`` substitutions (the base
values were written, exit 0, no word), and read normalized unsigned
TEXCOORD_0 of a file of several primitives as the integers stored (``vt
98 63199``) while a warning said they were left out. Every GLB is built
here byte by byte (its JSON and binary chunks), and every output is read
back here as text: never with the code under test.
"""


import numpy as np
import pytest
from glb_chunks import glb_bytes
from meshes_for_tests import icosphere

from perlin_warp.cli import main

FAST = ["--device", "cpu", "-q"]
FLOAT, BYTE, UBYTE, SHORT, USHORT, UINT = 5126, 5120, 5121, 5122, 5123, 5125
_NUMPY = {FLOAT: "<f4", BYTE: "i1", UBYTE: "u1", SHORT: "<i2", USHORT: "<u2", UINT: "<u4"}
_TYPES = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4"}
MATERIAL = {"name": "m", "pbrMetallicRoughness": {"baseColorFactor": [1, 0.5, 0.5, 1]}}


def run(*argv):
    return main([str(a) for a in argv])


class Glb:
    """A GLB's JSON and binary chunk, built here: buffer views of raw bytes and accessors naming them."""

    def __init__(self):
        self.binary = bytearray()
        self.views, self.accessors = [], []

    def view(self, raw: bytes) -> int:
        self.binary += b"\0" * (-len(self.binary) % 4)
        self.views.append({"buffer": 0, "byteOffset": len(self.binary), "byteLength": len(raw)})
        self.binary += raw
        return len(self.views) - 1

    def accessor(self, values, kind, plain=True, **extra) -> int:
        """An accessor of ``values`` as ``kind`` (in a view of its own; with ``plain`` False, none)."""
        rows = np.ascontiguousarray(values, dtype=_NUMPY[kind]).reshape(len(values), -1)
        accessor = {"componentType": kind, "count": len(rows), "type": _TYPES[rows.shape[1]], **extra}
        if plain:
            accessor["bufferView"] = self.view(rows.tobytes())
        self.accessors.append(accessor)
        return len(self.accessors) - 1

    def sparse(self, at, values, value_kind, index_kind=UINT, lead=0) -> dict:
        """A ``sparse`` entry putting ``values`` at rows ``at``: indices then values in one view, ``lead`` bytes in."""
        indices = np.asarray(at, dtype=_NUMPY[index_kind]).tobytes()
        indices += b"\xee" * (-len(indices) % 4)
        raw = b"\xee" * lead + indices + np.ascontiguousarray(values, dtype=_NUMPY[value_kind]).tobytes()
        view = self.view(raw)
        return {"count": len(at), "indices": {"bufferView": view, "byteOffset": lead, "componentType": index_kind},
                "values": {"bufferView": view, "byteOffset": lead + len(indices)}}

    def write(self, path, primitives, nodes=({"mesh": 0},), materials=(), **top):
        """The GLB file at ``path``; ``top``: more members of the glTF's top level (``extensionsRequired``, ...)."""
        gltf = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": list(range(len(nodes)))}],
                "nodes": list(nodes), "meshes": [{"primitives": list(primitives)}], "accessors": self.accessors,
                "bufferViews": self.views, "buffers": [{"byteLength": len(self.binary)}], **top}
        if materials:
            gltf["materials"] = list(materials)
        with open(path, "wb") as f:
            f.write(glb_bytes(gltf, self.binary))
        return str(path)


def positions(glb: Glb, v, **extra) -> int:
    v = np.asarray(v, np.float32)
    return glb.accessor(v, FLOAT, min=v.min(axis=0).tolist(), max=v.max(axis=0).tolist(), **extra)


def obj_rows(path, key):
    return np.array([line.split()[1:] for line in open(path) if line.startswith(key + " ")], dtype=np.float64)


def obj_corners(path):
    """The (v, vt) index of each corner of the OBJ's f lines, 0-based: two (m,) int arrays."""
    corners = [c.split("/") for line in open(path) if line.startswith("f ") for c in line.split()[1:]]
    return np.array([int(c[0]) - 1 for c in corners]), np.array([int(c[1]) - 1 for c in corners])


def one_error(err: str, path) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    assert "error:" in lines[0] and str(path) in lines[0], lines[0]
    return lines[0]


# --------------------------------------------------------------------------- sparse accessors


def test_sparse_positions_are_substituted(tmp_path):
    v, f = icosphere(1)
    base = v.astype(np.float32)
    base[[5, 17]] = 10.0  # (the base values the sparse entries replace: written before, without a word)
    glb = Glb()
    moved = v[[5, 17]].astype(np.float32)
    primitive = {"attributes": {"POSITION": positions(glb, base, sparse=glb.sparse([5, 17], moved, FLOAT, UBYTE, 4))},
                 "indices": glb.accessor(f.reshape(-1), UINT, type="SCALAR")}
    src = glb.write(tmp_path / "sparse.glb", [primitive])
    assert run("displace", src, tmp_path / "out.obj", "--bump", *FAST) == 0
    np.testing.assert_array_equal(obj_rows(tmp_path / "out.obj", "v"), v.astype(np.float32))


def test_sparse_positions_of_a_second_primitive_are_substituted_where_its_node_places_it(tmp_path):
    # Two primitives merged into one mesh, placed by a node's translation: the substitution follows them.
    v, f = icosphere(1)
    glb = Glb()
    base = v.astype(np.float32) + np.float32(3)
    base[5] = -20.0
    second = positions(glb, base, sparse=glb.sparse([5], v[5:6].astype(np.float32) + np.float32(3), FLOAT))
    primitives = [{"attributes": {"POSITION": positions(glb, v)}, "indices": glb.accessor(f.reshape(-1), UINT)},
                  {"attributes": {"POSITION": second}, "indices": glb.accessor(f.reshape(-1), UINT)}]
    src = glb.write(tmp_path / "two.glb", primitives, nodes=[{"mesh": 0, "translation": [0, 0, 7]}])
    assert run("displace", src, tmp_path / "out.obj", "--bump", *FAST) == 0
    written = obj_rows(tmp_path / "out.obj", "v")
    meant = np.concatenate([v.astype(np.float32), v.astype(np.float32) + np.float32(3)]) + [0, 0, 7]
    order = lambda rows: rows[np.lexsort(rows.T[::-1])]  # (whatever order the merge gave them)
    np.testing.assert_allclose(order(written), order(meant), rtol=0, atol=1e-6)


def test_positions_of_only_sparse_entries_are_zeros_elsewhere(tmp_path):
    # An accessor without a buffer view is zeros, its sparse entries set: a tetrahedron with a corner at 0.
    corners = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], np.float32)
    f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    glb = Glb()
    accessor = glb.accessor(np.zeros((4, 3)), FLOAT, plain=False, min=[0, 0, 0], max=[1, 1, 1],
                            sparse=glb.sparse([1, 2, 3], corners[1:], FLOAT, USHORT))
    primitive = {"attributes": {"POSITION": accessor}, "indices": glb.accessor(f.reshape(-1), UINT)}
    src = glb.write(tmp_path / "tet.glb", [primitive])
    assert run("displace", src, tmp_path / "out.obj", "--bump", *FAST) == 0
    np.testing.assert_array_equal(obj_rows(tmp_path / "out.obj", "v"), corners)


def test_sparse_triangle_indices_are_substituted(tmp_path):
    v, f = icosphere(1)
    glb = Glb()
    base = f.reshape(-1).copy()
    base[3:6] = 0  # (triangle 1 collapsed in the base: the sparse entries give its corners back)
    indices = glb.accessor(base, UINT, sparse=glb.sparse([3, 4, 5], f[1], UINT, UBYTE))
    src = glb.write(tmp_path / "faces.glb", [{"attributes": {"POSITION": positions(glb, v)}, "indices": indices}])
    assert run("displace", src, tmp_path / "out.off", "--bump", *FAST) == 0
    lines = open(tmp_path / "out.off").read().split("\n")
    faces = np.array([line.split()[1:] for line in lines[2 + len(v):2 + len(v) + len(f)]], dtype=np.int64)
    np.testing.assert_array_equal(faces, f)


def test_sparse_colour_0_beside_a_texture_is_substituted(tmp_path, capsys):
    # The command reads such colours from the file itself: a sparse one was said to be left out.
    v, f = icosphere(1)
    colours = np.column_stack([(v + 1) / 2, np.full(len(v), 0.5)]).astype(np.float32)
    base = colours.copy()
    base[[2, 9]] = 0.0
    glb = Glb()
    uv = ((v[:, :2] + 1) / 2).astype(np.float32)
    sparse = glb.sparse([2, 9], colours[[2, 9]], FLOAT)
    primitive = {"attributes": {"POSITION": positions(glb, v), "TEXCOORD_0": glb.accessor(uv, FLOAT),
                                "COLOR_0": glb.accessor(base, FLOAT, sparse=sparse)},
                 "indices": glb.accessor(f.reshape(-1), UINT), "material": 0}
    src = glb.write(tmp_path / "colours.glb", [primitive], materials=[MATERIAL])
    assert run("displace", src, tmp_path / "out.obj", "--bump", *FAST) == 0
    assert "COLOR_0" not in capsys.readouterr().err
    np.testing.assert_allclose(obj_rows(tmp_path / "out.obj", "v")[:, 3:], colours, rtol=0, atol=1e-7)


@pytest.mark.parametrize("at, index_kind, words", [([5, 999], UINT, "past its"), ([7, 5], UINT, "strictly increase"),
                                                    ([5, 7], FLOAT, "component type 5126")])
def test_a_sparse_accessor_that_cannot_be_read_is_one_error_naming_it(tmp_path, capsys, at, index_kind, words):
    v, f = icosphere(1)
    glb = Glb()
    accessor = positions(glb, v, sparse=glb.sparse(at, v[[5, 7]], FLOAT, UINT))
    primitive = {"attributes": {"POSITION": accessor}, "indices": glb.accessor(f.reshape(-1), UINT)}
    if index_kind != UINT:
        glb.accessors[accessor]["sparse"]["indices"]["componentType"] = index_kind
    src = glb.write(tmp_path / "bad.glb", [primitive])
    assert run("displace", src, tmp_path / "out.obj", *FAST) == 1
    line = one_error(capsys.readouterr().err, src)
    assert f"accessor {accessor} (POSITION" in line and words in line, line
    assert not (tmp_path / "out.obj").exists()


# --------------------------------------------------------------------------- quantised TEXCOORD_0


@pytest.mark.parametrize("kind", [USHORT, UBYTE])
def test_quantised_texture_coordinates_of_two_primitives_are_the_fractions_they_stand_for(tmp_path, capsys, kind):
    # trimesh read them as the integers stored (and turned v as 1 - v in unsigned integers: wrapped).
    v, f = icosphere(1)
    top = np.iinfo(_NUMPY[kind]).max
    stored = np.random.default_rng(3).integers(0, top + 1, (len(v), 2))
    glb = Glb()
    primitives = []
    for k in range(2):
        primitives.append({"attributes": {"POSITION": positions(glb, v + [3 * k, 0, 0]),
                                          "TEXCOORD_0": glb.accessor(stored, kind, normalized=True)},
                           "indices": glb.accessor(f.reshape(-1), UINT), "material": 0})
    src = glb.write(tmp_path / "q2.glb", primitives, materials=[MATERIAL])
    assert run("displace", src, tmp_path / "out.obj", "--bump", *FAST) == 0
    err = capsys.readouterr().err
    said = [line for line in err.splitlines() if "texture coordinates" in line or "TEXCOORD" in line]
    assert len(said) == 1 and "are kept" in said[0] and "left out: " not in said[0], said
    vt, (v_of, vt_of) = obj_rows(tmp_path / "out.obj", "vt"), obj_corners(tmp_path / "out.obj")
    written = obj_rows(tmp_path / "out.obj", "v")
    # each written vertex's row in its primitive: the row of the file's vertex at its place
    placed = np.concatenate([v, v + [3, 0, 0]])
    row = np.argmin(np.linalg.norm(written[:, None, :] - placed[None], axis=2), axis=1) % len(v)
    meant = np.column_stack([stored[:, 0] / top, 1 - stored[:, 1] / top])  # (glTF's v turned, as trimesh turns floats)
    np.testing.assert_allclose(vt[vt_of], meant[row[v_of]], rtol=0, atol=1e-7)


@pytest.mark.parametrize("kind", [SHORT, BYTE, USHORT, UBYTE])
def test_quantised_positions_are_the_fractions_they_stand_for_placed_by_their_node(tmp_path, capsys, kind):
    # KHR_mesh_quantization (gltfpack writes it): trimesh read normalized integer positions as the integers
    # stored, 127 to 65535 times too large, exit 0, without a word.
    v, f = icosphere(1)
    info = np.iinfo(_NUMPY[kind])
    unit = (v - v.min(axis=0)) / np.ptp(v, axis=0)  # (0 .. 1)
    fractions = unit if info.min == 0 else 2 * unit - 1  # (signed: -1 .. 1)
    stored = np.round(fractions * info.max).astype(_NUMPY[kind])
    stored[0, 0] = info.min  # (signed: -128 stands for -1, as -127 does)
    glb = Glb()
    primitive = {"attributes": {"POSITION": glb.accessor(stored, kind, normalized=True,
                                                         min=stored.min(axis=0).tolist(),
                                                         max=stored.max(axis=0).tolist())},
                 "indices": glb.accessor(f.reshape(-1), UINT)}
    src = glb.write(tmp_path / "q.glb", [primitive], nodes=[{"mesh": 0, "scale": [2.0, 3.0, 4.0],
                                                             "translation": [1.0, 0.0, -1.0]}],
                    materials=[])
    assert run("displace", src, tmp_path / "out.obj", "--amplitude", "0", *FAST) == 0
    written = obj_rows(tmp_path / "out.obj", "v")
    meant = np.maximum(stored / np.float64(info.max), -1.0) * [2.0, 3.0, 4.0] + [1.0, 0.0, -1.0]
    assert written.shape == meant.shape
    np.testing.assert_allclose(np.sort(written, axis=0), np.sort(meant, axis=0), rtol=0, atol=1e-6)
    assert "Traceback" not in capsys.readouterr().err


# --------------------------------------------------------------------------- meshes merged


def test_texture_coordinates_of_only_some_merged_meshes_are_said_to_be_left_out(tmp_path, capsys):
    # trimesh merges texture visuals only with texture visuals: a textured mesh beside one without
    # texture coordinates lost them (and its material) in the merged mesh, with no word said.
    v, f = icosphere(1)
    glb = Glb()
    uv = np.random.default_rng(4).random((len(v), 2))
    textured = {"attributes": {"POSITION": positions(glb, v), "TEXCOORD_0": glb.accessor(uv, FLOAT)},
                "indices": glb.accessor(f.reshape(-1), UINT), "material": 0}
    plain = {"attributes": {"POSITION": positions(glb, v + [3, 0, 0])}, "indices": glb.accessor(f.reshape(-1), UINT)}
    src = glb.write(tmp_path / "mixed.glb", [textured, plain], materials=[MATERIAL])
    assert run("displace", src, tmp_path / "out.obj", *FAST) == 0
    err = capsys.readouterr().err
    assert not obj_rows(tmp_path / "out.obj", "vt").size  # (what the warning owns up to)
    said = [line for line in err.splitlines() if "texture coordinates and materials" in line]
    assert len(said) == 1 and "left out" in said[0] and "only 1 of its 2 meshes" in said[0], err


def test_texture_coordinates_of_every_merged_mesh_are_kept_without_that_warning(tmp_path, capsys):
    v, f = icosphere(1)
    glb = Glb()
    uv = np.random.default_rng(5).random((2, len(v), 2))
    primitives = [{"attributes": {"POSITION": positions(glb, v + [3 * k, 0, 0]), "TEXCOORD_0": glb.accessor(uv[k], FLOAT)},
                   "indices": glb.accessor(f.reshape(-1), UINT), "material": 0} for k in range(2)]
    src = glb.write(tmp_path / "both.glb", primitives, materials=[MATERIAL])
    assert run("displace", src, tmp_path / "out.obj", *FAST) == 0
    assert "texture coordinates and materials" not in capsys.readouterr().err
    vt, (v_of, vt_of) = obj_rows(tmp_path / "out.obj", "vt"), obj_corners(tmp_path / "out.obj")
    written = obj_rows(tmp_path / "out.obj", "v")
    placed = np.concatenate([v, v + [3, 0, 0]])
    row = np.argmin(np.linalg.norm(written[:, None, :] - placed[None], axis=2), axis=1)
    meant = np.concatenate([uv[0], uv[1]]) * [1, -1] + [0, 1]  # (glTF's v turned)
    np.testing.assert_allclose(vt[vt_of], meant[row[v_of]], rtol=0, atol=1e-6)


def test_a_nan_node_matrix_is_one_error_without_numpys_warning(tmp_path, capsys):
    # numpy's RuntimeWarning of the merge's determinant (and its source line) came before the error line.
    import warnings

    v, f = icosphere(1)
    glb = Glb()
    primitive = {"attributes": {"POSITION": positions(glb, v)}, "indices": glb.accessor(f.reshape(-1), UINT)}
    src = glb.write(tmp_path / "nan.glb", [primitive], nodes=[{"mesh": 0, "matrix": [float("nan")] * 16}])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert run("displace", src, tmp_path / "out.obj", *FAST) == 1
    assert [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)] == []
    assert "NaN or infinite" in one_error(capsys.readouterr().err, src)


@pytest.mark.parametrize("indexed", [True, False])
def test_a_triangle_fan_is_read_as_its_triangles(tmp_path, indexed):
    # trimesh reads no TRIANGLE_FAN primitive (mode 6): "no mesh in it". A hexagon fanned around its centre:
    # the same output as the same triangles listed (mode 4, glTF's fan order (v[i+1], v[i+2], v[0])).
    angles = np.arange(6) * np.pi / 3
    v = np.concatenate([[[0, 0, 0.2]], np.column_stack([np.cos(angles), np.sin(angles), np.zeros(6)])])
    fan = np.array([0, 1, 2, 3, 4, 5, 6, 1])
    triangles = np.array([[fan[i + 1], fan[i + 2], fan[0]] for i in range(len(fan) - 2)])
    as_fan, listed = Glb(), Glb()
    if indexed:
        primitive = {"attributes": {"POSITION": positions(as_fan, v)}, "indices": as_fan.accessor(fan, UINT), "mode": 6}
    else:  # (no indices: the vertices in order are the fan)
        primitive = {"attributes": {"POSITION": positions(as_fan, v[fan])}, "mode": 6}
        triangles = np.array([[i + 1, i + 2, 0] for i in range(len(fan) - 2)])
        v = v[fan]
    src = as_fan.write(tmp_path / "fan.glb", [primitive])
    plain = listed.write(tmp_path / "listed.glb", [{"attributes": {"POSITION": positions(listed, v)},
                                                     "indices": listed.accessor(triangles.reshape(-1), UINT)}])
    assert run("displace", src, tmp_path / "fan.obj", *FAST) == 0
    assert run("displace", plain, tmp_path / "listed.obj", *FAST) == 0
    fan_text = (tmp_path / "fan.obj").read_text().split("\n", 1)[1]  # (past the header naming its input)
    assert fan_text == (tmp_path / "listed.obj").read_text().split("\n", 1)[1]
    assert sum(line.startswith("f ") for line in fan_text.splitlines()) == 6


# --------------------------------------------------------------------------- where the data lies


def _bad_layout(glb: Glb, where: str) -> None:
    view = glb.views[glb.accessors[0]["bufferView"]]  # (the positions')
    if where == "view past the chunk":
        view["byteOffset"] = 1 << 20
    elif where == "accessor past its view":
        view["byteLength"] -= 12
    elif where == "stride under the element":
        view["byteStride"] = 8
    elif where == "offset past its view":
        glb.accessors[0]["byteOffset"] = 4


@pytest.mark.parametrize("where, said", [
    # trimesh: an empty AssertionError
    ("view past the chunk", "its buffer view 0 (bytes 1048576 to 1049080) reaches past the binary chunk's"),
    # trimesh: numpy's "cannot reshape array of size 123 into shape (42,3)"
    ("accessor past its view", "its accessor 0 (POSITION of mesh 0, primitive 0) needs 504 bytes from byte 0 of "
                               "buffer view 0, which holds 492"),
    ("offset past its view", "its accessor 0 (POSITION of mesh 0, primitive 0) needs 504 bytes from byte 4"),
    # trimesh: read without a word, each vertex of overlapping bytes
    ("stride under the element", "its buffer view 0 has a byteStride of 8 bytes, under the 12 bytes of each element "
                                 "of accessor 0 (POSITION of mesh 0, primitive 0): its rows would overlap"),
])
def test_data_lying_outside_its_view_or_chunk_is_one_error_naming_it(tmp_path, capsys, where, said):
    v, f = icosphere(1)
    glb = Glb()
    primitive = {"attributes": {"POSITION": positions(glb, v)}, "indices": glb.accessor(f.reshape(-1), UINT)}
    _bad_layout(glb, where)
    src = glb.write(tmp_path / "bad.glb", [primitive])
    assert run("displace", src, tmp_path / "out.obj", *FAST) == 1
    assert f"not a valid GLB file: {said}" in one_error(capsys.readouterr().err, src)
    assert not (tmp_path / "out.obj").exists()


def test_a_stride_wider_than_the_element_is_read_as_glTF_lays_it_out(tmp_path):
    # Interleaved rows (position, then 4 bytes of something else) with byteStride 16: the check passes them.
    v, f = icosphere(1)
    glb = Glb()
    rows = np.zeros(len(v), dtype=[("p", "<f4", 3), ("pad", "<f4")])
    rows["p"] = v
    rows["pad"] = 7.0
    view = glb.view(rows.tobytes())
    glb.views[view]["byteStride"] = 16
    vf = np.asarray(v, np.float32)
    glb.accessors.append({"componentType": FLOAT, "count": len(v), "type": "VEC3", "bufferView": view,
                          "min": vf.min(axis=0).tolist(), "max": vf.max(axis=0).tolist()})
    primitive = {"attributes": {"POSITION": 0}, "indices": glb.accessor(f.reshape(-1), UINT)}
    src = glb.write(tmp_path / "strided.glb", [primitive])
    assert run("displace", src, tmp_path / "out.obj", "--amplitude", "0", *FAST) == 0
    np.testing.assert_allclose(obj_rows(tmp_path / "out.obj", "v"), v, atol=1e-6)


@pytest.mark.parametrize("where, said", [
    ("accessor", "its indices of mesh 0, primitive 0 names the accessor 9, which it does not have (2 accessors)"),
    ("view", "its accessor 0 (POSITION of mesh 0, primitive 0) names the buffer view 5, which it does not have"),
    ("count", "its accessor 0 (POSITION of mesh 0, primitive 0) has the count -5, not a whole number"),
])
def test_an_accessor_or_view_it_does_not_have_is_one_error(tmp_path, capsys, where, said):
    # trimesh: a bare IndexError, or (a negative count) faces "outside" a mesh of the wrong size.
    v, f = icosphere(1)
    glb = Glb()
    primitive = {"attributes": {"POSITION": positions(glb, v)}, "indices": glb.accessor(f.reshape(-1), UINT)}
    if where == "accessor":
        primitive["indices"] = 9
    elif where == "view":
        glb.accessors[0]["bufferView"] = 5
    else:
        glb.accessors[0]["count"] = -5
    src = glb.write(tmp_path / "bad.glb", [primitive])
    assert run("displace", src, tmp_path / "out.obj", *FAST) == 1
    assert f"not a valid GLB file: {said}" in one_error(capsys.readouterr().err, src)


@pytest.mark.parametrize("extension", ["KHR_draco_mesh_compression", "EXT_meshopt_compression",
                                       "EXT_mesh_gpu_instancing"])
def test_a_required_extension_it_does_not_read_is_one_error_naming_it(tmp_path, capsys, extension):
    # Draco data was read as "all its vertices at one point", meshopt's as an IndexError; with plain fallback
    # bytes beside a required extension the fallback was displaced, exit 0, although glTF says a reader that
    # does not support a required extension must not load the file.
    v, f = icosphere(1)
    glb = Glb()
    primitive = {"attributes": {"POSITION": positions(glb, v)}, "indices": glb.accessor(f.reshape(-1), UINT)}
    used = ["KHR_texture_transform", extension]
    src = glb.write(tmp_path / "x.glb", [primitive], extensionsUsed=used, extensionsRequired=used)
    assert run("displace", src, tmp_path / "out.obj", *FAST) == 1
    said = one_error(capsys.readouterr().err, src)
    assert f"requires the glTF extension {extension}" in said and "KHR_texture_transform" not in said, said
    assert not (tmp_path / "out.obj").exists()


def test_float_colours_past_0_to_1_are_said_to_be_clamped(tmp_path, capsys):
    # trimesh clamps them into its bytes: red 2.0 became 1 and -0.5 became 0, exit 0, without a word.
    v, f = icosphere(1)
    colours = np.tile([[0.2, 0.4, 0.6]], (len(v), 1))
    colours[0] = [2.0, -0.5, 0.5]
    glb = Glb()
    primitive = {"attributes": {"POSITION": positions(glb, v), "COLOR_0": glb.accessor(colours, FLOAT)},
                 "indices": glb.accessor(f.reshape(-1), UINT)}
    src = glb.write(tmp_path / "c.glb", [primitive])
    assert run("displace", src, tmp_path / "out.obj", "--amplitude", "0", *FAST) == 0
    assert (f"the COLOR_0 vertex colours of {src!r} are clamped to 0..1: some of its values are not in 0..1"
            in capsys.readouterr().err)
    glb = Glb()
    primitive = {"attributes": {"POSITION": positions(glb, v), "COLOR_0": glb.accessor(np.clip(colours, 0, 1), FLOAT)},
                 "indices": glb.accessor(f.reshape(-1), UINT)}
    src = glb.write(tmp_path / "in_range.glb", [primitive])
    assert run("displace", src, tmp_path / "out2.obj", "--amplitude", "0", *FAST) == 0
    assert "clamped" not in capsys.readouterr().err


@pytest.mark.parametrize("indexed", [True, False])
def test_a_triangle_list_of_corners_not_a_multiple_of_3_is_one_error(tmp_path, capsys, indexed):
    # trimesh: numpy's "cannot reshape array of size 11 into shape (3)".
    v, f = icosphere(1)
    glb = Glb()
    if indexed:
        primitive = {"attributes": {"POSITION": positions(glb, v)}, "indices": glb.accessor(f.reshape(-1)[:-1], UINT)}
        said = f"is a list of triangles, but its {f.size - 1} indices are not a multiple of 3"
    else:
        primitive = {"attributes": {"POSITION": positions(glb, v[f.reshape(-1)][:-2])}}
        said = f"is a list of triangles, but its {f.size - 2} vertices (no indices) are not a multiple of 3"
    src = glb.write(tmp_path / "bad.glb", [primitive])
    assert run("displace", src, tmp_path / "out.obj", *FAST) == 1
    assert f"not a valid GLB file: its mesh 0, primitive 0 {said}" in one_error(capsys.readouterr().err, src)


@pytest.mark.parametrize("mode, said", [
    (3, "holds no mesh with faces (its primitives are line strips): there is no surface to displace"),
    (2, "holds no mesh with faces (its primitives are line loops): there is no surface to displace"),
    (7, "not a valid GLB file: its mesh 0, primitive 0 is drawn in mode 7, which glTF does not define (0-6)"),
])
def test_primitives_without_faces_or_of_an_undefined_mode_are_said_as_such(tmp_path, capsys, mode, said):
    # They were "no mesh in it (an empty, truncated or invalid GLB file)", though the file is none of these.
    v, f = icosphere(1)
    glb = Glb()
    primitive = {"attributes": {"POSITION": positions(glb, v)}, "mode": mode}
    src = glb.write(tmp_path / "lines.glb", [primitive])
    assert run("displace", src, tmp_path / "out.obj", *FAST) == 1
    assert said in one_error(capsys.readouterr().err, src)


def _outside_buffer_glb(tmp_path, uri, raw: bytes, v, f):
    """A GLB of one primitive whose buffer 0 is ``uri`` (its bytes ``raw``: positions then indices), no BIN data."""
    positions_bytes = np.asarray(v, "<f4").tobytes()
    gltf = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
            "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
            "accessors": [{"bufferView": 0, "componentType": FLOAT, "count": len(v), "type": "VEC3",
                           "min": v.min(axis=0).tolist(), "max": v.max(axis=0).tolist()},
                          {"bufferView": 1, "componentType": UINT, "count": f.size, "type": "SCALAR"}],
            "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": len(positions_bytes)},
                            {"buffer": 0, "byteOffset": len(positions_bytes), "byteLength": f.size * 4}],
            "buffers": [{"uri": uri, "byteLength": len(raw)}]}
    path = tmp_path / "outside.glb"
    path.write_bytes(glb_bytes(gltf, b""))
    return str(path)


@pytest.mark.parametrize("where", ["data", "file", "short data", "short file", "missing", "elsewhere", "not base64"])
def test_a_buffer_outside_the_glb_is_read_or_one_error_saying_what_is_wrong(tmp_path, capsys, where):
    # trimesh: an empty AssertionError for too few bytes, base64's message, and for a path outside the folder
    # advice for its Python API ("pass FilePathResolver(path, allow_anywhere=True)").
    import base64

    v, f = icosphere(1)
    raw = np.asarray(v, "<f4").tobytes() + np.asarray(f, "<u4").tobytes()
    held = raw[:40] if "short" in where else raw
    if "data" in where:
        uri = "data:application/octet-stream;base64," + base64.b64encode(held).decode()
    elif where == "not base64":
        uri = "data:application/octet-stream;base64,@@@@"
    elif where == "elsewhere":
        (tmp_path / "other").mkdir()
        (tmp_path / "other" / "b.bin").write_bytes(raw)
        uri = "../other/b.bin"
    else:
        uri = "b%20uffer.bin"
        if where != "missing":
            (tmp_path / "sub").mkdir()
            (tmp_path / "sub" / "b uffer.bin").write_bytes(held)
    src = tmp_path / "sub" / "x.glb"
    src.parent.mkdir(exist_ok=True)
    src = _outside_buffer_glb(src.parent, uri, raw, v, f)
    code = run("displace", src, tmp_path / "out.obj", "--amplitude", "0", *FAST)
    if where in ("data", "file"):
        assert code == 0
        np.testing.assert_allclose(np.sort(obj_rows(tmp_path / "out.obj", "v"), axis=0), np.sort(v, axis=0),
                                   atol=1e-6)
        return
    said = {"short data": f"its buffer 0 (data: URI) holds 40 bytes, under the {len(raw)} its byteLength declares",
            "short file": f"its buffer 0 (file 'b uffer.bin') holds 40 bytes, under the {len(raw)}",
            "missing": "its buffer 0 is the file 'b uffer.bin' beside it, which is not there",
            "elsewhere": "its buffer 0 is the file '../other/b.bin', outside the GLB's folder",
            "not base64": "its buffer 0's data: URI is not valid base64"}[where]
    assert code == 1
    assert said in one_error(capsys.readouterr().err, src)


def test_a_buffer_file_named_as_its_uri_is_written_is_read(tmp_path):
    # A file literally named 'a%20b.bin' (against glTF's encoding, but trimesh reads it): the check looked only
    # for 'a b.bin' and refused the file.
    v, f = icosphere(1)
    raw = np.asarray(v, "<f4").tobytes() + np.asarray(f, "<u4").tobytes()
    (tmp_path / "a%20b.bin").write_bytes(raw)
    src = _outside_buffer_glb(tmp_path, "a%20b.bin", raw, v, f)
    assert run("displace", src, tmp_path / "out.obj", "--amplitude", "0", *FAST) == 0


def test_a_view_past_a_buffer_outside_the_glb_is_one_error(tmp_path, capsys):
    # The buffer file holds all its byteLength says, but that is less than the views ask: trimesh's empty
    # AssertionError; the view checks skipped buffers outside the file.
    v, f = icosphere(1)
    raw = (np.asarray(v, "<f4").tobytes() + np.asarray(f, "<u4").tobytes())[:40]
    (tmp_path / "b.bin").write_bytes(raw)
    src = _outside_buffer_glb(tmp_path, "b.bin", raw, v, f)
    assert run("displace", src, tmp_path / "out.obj", *FAST) == 1
    said = one_error(capsys.readouterr().err, src)
    assert f"its buffer view 0 (bytes 0 to {v.size * 4}) reaches past the buffer 0's 40 bytes" in said, said
