"""Closed-set recognition by nearest neighbour: eigenfaces (PCA of aligned grey faces, Turk &
Pentland 1991, the dissertation's recogniser, sec 5.2.5) or dlib's embeddings, and accuracy
per bin."""

from __future__ import annotations

from collections import defaultdict

import numpy as np
from sklearn.decomposition import PCA

EIGENFACES = 50  # principal components kept (fewer when the gallery is smaller)


def nearest(gallery: np.ndarray, labels: list[str], probes: np.ndarray) -> list[str]:
    """The label of each probe's nearest gallery vector (Euclidean)."""
    g = np.asarray(gallery, np.float64)
    p = np.asarray(probes, np.float64)
    d = (p**2).sum(1)[:, None] - 2 * p @ g.T + (g**2).sum(1)[None]
    return [labels[i] for i in np.argmin(d, axis=1)]


def eigenfaces(gallery: np.ndarray, labels: list[str], probes: np.ndarray) -> list[str]:
    """Nearest neighbour in the eigenface space of the gallery (PCA fitted on it alone)."""
    n = min(EIGENFACES, len(gallery) - 1, gallery.shape[1])
    if n < 1:
        return nearest(gallery, labels, probes)
    pca = PCA(
        n_components=n,
        svd_solver="randomized" if n < 0.8 * len(gallery) else "full",
        random_state=0,
    ).fit(gallery)
    return nearest(pca.transform(gallery), labels, pca.transform(probes))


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
