"""perlin_warp's warnings name the user's line, whichever entry point and mesh type led there."""

import warnings

import numpy as np
import pytest
import trimesh
from meshes_for_tests import icosphere

import perlin_warp as pw

COARSE = pw.Noise(frequency=40.0, octaves=2, seed=1)  # wavelength far under a few edges of icosphere(1)


def _origins(category, call):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        call()
    return [(w.filename, w.lineno) for w in caught if w.category is category]


def _line_of(text):
    with open(__file__) as source:
        return next(i for i, line in enumerate(source, 1) if text in line and "_line_of" not in line)


def test_coarse_mesh_warning_names_the_callers_line_from_every_entry_point():
    vertices, faces = icosphere(1)
    prepared = pw.prepare((vertices, faces), device="cpu")
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    assert _origins(pw.CoarseMeshWarning, lambda: pw.displace((vertices, faces), COARSE, device="cpu")) == [
        (__file__, _line_of("lambda: pw.displace((vertices, faces), COARSE"))]
    assert _origins(pw.CoarseMeshWarning, lambda: pw.displace(mesh, COARSE, device="cpu")) == [
        (__file__, _line_of("lambda: pw.displace(mesh, COARSE"))]
    assert _origins(pw.CoarseMeshWarning, lambda: pw.displace(prepared, COARSE)) == [
        (__file__, _line_of("lambda: pw.displace(prepared, COARSE"))]


def test_height_name_warning_names_the_callers_line():
    vertices, faces = icosphere(1)
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    mesh.vertex_attributes["height"] = np.zeros(len(vertices))
    gentle = pw.Noise(frequency=1.0, octaves=1, seed=1)
    assert _origins(pw.HeightRenamedWarning, lambda: pw.displace(mesh, gentle, device="cpu")) == [
        (__file__, _line_of("lambda: pw.displace(mesh, gentle"))]


def test_height_name_warning_from_pyvista_names_the_callers_line():
    pv = pytest.importorskip("pyvista")
    sphere = pv.Sphere()
    sphere.point_data["height"] = np.zeros(sphere.n_points)
    gentle = pw.Noise(frequency=1.0, octaves=1, seed=1)
    assert _origins(pw.HeightRenamedWarning, lambda: pw.displace(sphere, gentle, device="cpu")) == [
        (__file__, _line_of("lambda: pw.displace(sphere, gentle"))]
