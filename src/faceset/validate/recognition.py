"""Closed-set recognition by nearest neighbour: eigenfaces (PCA of aligned grey faces, Turk &
Pentland 1991, the dissertation's recogniser, sec 5.2.5) or dlib's embeddings, and accuracy
per bin."""

from __future__ import annotations

from collections import defaultdict

import numpy as np

EIGENFACES = 50  # principal components kept (fewer when the gallery is smaller)


def nearest(gallery: np.ndarray, labels: list[str], probes: np.ndarray) -> list[str]:
    """The label of each probe's nearest gallery vector (Euclidean)."""
    g = np.asarray(gallery, np.float64)
    p = np.asarray(probes, np.float64)
    d = (p**2).sum(1)[:, None] - 2 * p @ g.T + (g**2).sum(1)[None]
    return [labels[i] for i in np.argmin(d, axis=1)]


POWER_ITERATIONS = 7  # of the randomized range finder (as scikit-learn's for few components)
OVERSAMPLING = 10  # extra random directions of the range finder


def principal_axes(gallery: np.ndarray, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The gallery's mean and its first ``n`` principal axes (n, D): the right singular
    vectors of the centred gallery X - mean = U S V^T with the largest singular values.

    Where n is well below the gallery's size they come from the randomized SVD of Halko,
    Martinsson & Tropp (2011, Algorithm 4.4): an orthonormal basis Q of the range of
    (X X^T)^q X Omega (Omega Gaussian, D x (n + OVERSAMPLING), q = POWER_ITERATIONS,
    re-orthonormalised after each product), then the exact SVD of the small Q^T X; otherwise
    the exact SVD of X."""
    x = np.asarray(gallery, np.float64)
    mean = x.mean(axis=0)
    x = x - mean
    k = n + OVERSAMPLING
    if k >= 0.8 * min(x.shape):
        return mean, np.linalg.svd(x, full_matrices=False)[2][:n]
    rng = np.random.default_rng(seed)
    q = np.linalg.qr(x @ rng.standard_normal((x.shape[1], k)))[0]
    for _ in range(POWER_ITERATIONS):
        q = np.linalg.qr(x.T @ q)[0]
        q = np.linalg.qr(x @ q)[0]
    return mean, np.linalg.svd(q.T @ x, full_matrices=False)[2][:n]


def eigenfaces(gallery: np.ndarray, labels: list[str], probes: np.ndarray) -> list[str]:
    """Nearest neighbour in the eigenface space of the gallery (PCA fitted on it alone):
    each face x as its coordinates (x - mean) V_n^T on the first n principal axes."""
    n = min(EIGENFACES, len(gallery) - 1, gallery.shape[1])
    if n < 1:
        return nearest(gallery, labels, probes)
    mean, axes = principal_axes(gallery, n)

    def project(x):
        return (np.asarray(x, np.float64) - mean) @ axes.T

    return nearest(project(gallery), labels, project(probes))


RECOGNISERS = {"eigenfaces": eigenfaces, "embedding": nearest}


def leave_one_out(
    recogniser,
    vectors: np.ndarray,
    labels: list[str],
    probes: list[int],
    extra: np.ndarray | None = None,
    extra_labels=(),
) -> list[str]:
    """Each probe (an index into ``vectors``) recognised against every other vector (and
    ``extra``): the same-condition upper bound without the probe in its own gallery."""
    out = []
    for i in probes:
        keep = np.arange(len(vectors)) != i
        gallery, names = vectors[keep], [labels[j] for j in np.flatnonzero(keep)]
        if extra is not None and len(extra):
            gallery = np.concatenate([gallery, extra])
            names = names + list(extra_labels)
        out += recogniser(gallery, names, vectors[i : i + 1])
    return out


def accuracy_by_bin(predicted: list[str], truth: list[str], bins: list[str]) -> dict:
    """{"overall": [correct, total], bin: [correct, total], ...}."""
    counts: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    for p, t, b in zip(predicted, truth, bins, strict=True):
        for key in ("overall", b):
            counts[key][0] += int(p == t)
            counts[key][1] += 1
    return dict(counts)


def rate(count: list[int]) -> float:
    return count[0] / count[1] if count[1] else float("nan")
