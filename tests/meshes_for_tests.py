"""Small analytic meshes for the tests, built here with numpy only."""

import numpy as np


def grid_plane(n=48, size=4.0):
    """An n x n vertex grid on z = 0 over [0, size]^2, two triangles per cell."""
    axis = np.linspace(0.0, size, n)
    x, y = np.meshgrid(axis, axis)
    vertices = np.stack([x.ravel(), y.ravel(), np.zeros(n * n)], axis=1)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return vertices, faces


def icosphere(level=3):
    """Unit icosphere: the icosahedron subdivided ``level`` times, projected to the sphere."""
    t = (1 + 5**0.5) / 2
    v = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
         (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2),
         (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11),
         (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    vertices = np.array(v, dtype=np.float64)
    vertices /= np.linalg.norm(vertices, axis=1, keepdims=True)
    faces = np.array(f)
    for _ in range(level):
        edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
        unique, inverse = np.unique(edges, axis=0, return_inverse=True)
        mids = vertices[unique].mean(axis=1)
        mids /= np.linalg.norm(mids, axis=1, keepdims=True)
        m = len(faces)
        ab, bc, ca = inverse[:m] + len(vertices), inverse[m : 2 * m] + len(vertices), inverse[2 * m :] + len(vertices)
        vertices = np.concatenate([vertices, mids])
        a, b, c = faces.T
        faces = np.concatenate([np.stack([a, ab, ca], 1), np.stack([ab, b, bc], 1), np.stack([ca, bc, c], 1), np.stack([ab, bc, ca], 1)])
    return vertices, faces


def split_every_face(vertices, faces):
    """Each face gets its own copies of its corners (a triangle soup, as STL stores it)."""
    return vertices[faces.reshape(-1)], np.arange(faces.size).reshape(-1, 3)


def uv_seamed_sphere(rings=12, segments=24):
    """Latitude-longitude sphere whose seam column (longitude 0 = 2 pi) is duplicated, with UVs."""
    theta = np.linspace(0, np.pi, rings + 1)
    phi = np.linspace(0, 2 * np.pi, segments + 1)  # last column repeats the first position
    T, P = np.meshgrid(theta, phi, indexing="ij")
    vertices = np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)], -1).reshape(-1, 3)
    # exact duplicates at the seam (cos/sin of 2 pi are not exactly those of 0)
    grid = vertices.reshape(rings + 1, segments + 1, 3)
    grid[:, -1] = grid[:, 0]
    uv = np.stack([P / (2 * np.pi), 1 - T / np.pi], -1).reshape(-1, 2)
    idx = np.arange((rings + 1) * (segments + 1)).reshape(rings + 1, segments + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    faces = np.concatenate([np.stack([a, d, c], 1), np.stack([a, c, b], 1)])
    return grid.reshape(-1, 3), faces, uv
