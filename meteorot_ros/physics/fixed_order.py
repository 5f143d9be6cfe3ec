"""Small linear algebra in a fixed order of operations, without BLAS or LAPACK.

numpy hands `@`, `np.dot`, `np.linalg.norm` of a vector, `eigh` and `det` to
the BLAS/LAPACK library it was built with (OpenBLAS in the wheels), which
picks its kernels for the CPU at run time: the same product comes out
different in the last bits on an AVX2 and an AVX-512 machine (through
numpy, the release attitudes, a body's principal frame and its direction
table all change with OPENBLAS_CORETYPE; test_cpu_independence shows that
these functions do not). A meteoroid's rotation is chaotic near the
nucleus, so a last-bit change of its attitude or inertia ends as a
different final spin, and a seeded population would depend on the CPU it
ran on. Everything on the path from a mesh and a seed to a final state
therefore uses these functions: element-wise products and sums in a fixed
order (IEEE arithmetic gives the same bits on every CPU), and a cyclic
Jacobi eigensolver for the 3x3 inertia tensor in plain Python floats.
"""

from __future__ import annotations

import math

import numpy as np


def dot(a, b) -> float:
    """sum_i a_i b_i of two short vectors, summed left to right."""
    total = 0.0
    for x, y in zip(np.asarray(a, dtype=float).ravel().tolist(),
                    np.asarray(b, dtype=float).ravel().tolist()):
        total += x * y
    return total


def norm(v) -> float:
    """The Euclidean norm of a short vector (sqrt of `dot(v, v)`)."""
    return math.sqrt(dot(v, v))


def row_norms(a: np.ndarray) -> np.ndarray:
    """(N, k) -> (N,) Euclidean norms of the rows, column by column in order."""
    a = np.asarray(a, dtype=float)
    total = a[:, 0] * a[:, 0]
    for k in range(1, a.shape[1]):
        total = total + a[:, k] * a[:, k]
    return np.sqrt(total)


def matmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a @ b for a short inner dimension (a (N, k), b (k, M), k small): the k
    products summed in order, element-wise."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.ndim != 2 or b.ndim != 2 or a.shape[1] != b.shape[0]:
        raise ValueError(f"matmul: shapes {a.shape} and {b.shape} do not fit")
    out = a[:, 0:1] * b[0:1, :]
    for k in range(1, a.shape[1]):
        out = out + a[:, k:k + 1] * b[k:k + 1, :]
    return out


def weighted_sums(a: np.ndarray, w: np.ndarray) -> np.ndarray:
    """a.T @ w for a long inner dimension (a (F, k), w (F, M) -> (k, M)): each
    of the k rows is an axis-0 sum of element-wise products, which numpy adds
    row after row (no BLAS, and the same order whatever the CPU's vector width)."""
    a = np.asarray(a, dtype=float)
    w = np.asarray(w, dtype=float)
    return np.stack([np.add.reduce(a[:, k:k + 1] * w, axis=0) for k in range(a.shape[1])])


def det3(m) -> float:
    """The determinant of a 3x3 matrix, expanded along the first row."""
    (a, b, c), (d, e, f), (g, h, i) = np.asarray(m, dtype=float).tolist()
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)


def symmetric_eigen3(m, sweeps: int = 50) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (ascending) and eigenvectors (columns) of a symmetric 3x3
    matrix by cyclic Jacobi rotations in Python floats.

    Converges quadratically; it stops when the off-diagonal part is below
    1e-30 of the norm or no rotation changes anything. The eigenvector signs
    are whatever the rotations give: callers fix them (body.orient_axes).
    """
    a = [[float(x) for x in row] for row in np.asarray(m, dtype=float).tolist()]
    if any(not math.isfinite(x) for row in a for x in row):
        raise ValueError(f"symmetric_eigen3: matrix not finite: {a}")
    v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    scale = sum(x * x for row in a for x in row)
    for _ in range(sweeps):
        off = a[0][1] ** 2 + a[0][2] ** 2 + a[1][2] ** 2
        if off <= 1e-30 * scale:
            break
        for p, q in ((0, 1), (0, 2), (1, 2)):
            if a[p][q] == 0.0:
                continue
            theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q])
            t = math.copysign(1.0, theta) / (abs(theta) + math.sqrt(theta * theta + 1.0))
            c = 1.0 / math.sqrt(t * t + 1.0)
            s = t * c
            for k in range(3):                      # A <- A J (columns p, q)
                akp, akq = a[k][p], a[k][q]
                a[k][p], a[k][q] = c * akp - s * akq, s * akp + c * akq
            for k in range(3):                      # A <- J^T A (rows p, q)
                apk, aqk = a[p][k], a[q][k]
                a[p][k], a[q][k] = c * apk - s * aqk, s * apk + c * aqk
            a[p][q] = a[q][p] = 0.0
            for k in range(3):                      # V <- V J
                vkp, vkq = v[k][p], v[k][q]
                v[k][p], v[k][q] = c * vkp - s * vkq, s * vkp + c * vkq
    values = np.array([a[0][0], a[1][1], a[2][2]])
    order = np.argsort(values, kind="stable")
    return values[order], np.array(v)[:, order]
