"""faceset's eigenfaces PCA (numpy, randomized: validate/recognition.py) against
scikit-learn's PCA, which it replaced: time and predictions on random clustered galleries
of eigenface size.

For each (gallery size N, dimension D): 40 identities, Gaussian clusters, 300 probes; both
keep 50 components (scikit-learn's randomized solver with random_state 0, as faceset used);
prints the seconds of each and the share of probes both recognise as the same identity.

Run: ``pip install -r bench/requirements.txt; python bench/eigenfaces_pca.py``.
"""

from __future__ import annotations

import time

import numpy as np

from faceset.validate.recognition import EIGENFACES, eigenfaces, nearest


def sklearn_eigenfaces(gallery, labels, probes):
    from sklearn.decomposition import PCA

    n = min(EIGENFACES, len(gallery) - 1, gallery.shape[1])
    solver = "randomized" if n < 0.8 * len(gallery) else "full"
    pca = PCA(n_components=n, svd_solver=solver, random_state=0).fit(gallery)
    return nearest(pca.transform(gallery), labels, pca.transform(probes))


def main():
    import sklearn.decomposition  # noqa: F401  (imported before the clock starts)

    rng = np.random.default_rng(0)
    for n, d in ((600, 4096), (2000, 4096)):
        centres = rng.normal(size=(40, d))
        labels = [str(i % 40) for i in range(n)]
        gallery = centres[np.arange(n) % 40] + 2.0 * rng.normal(size=(n, d))
        probes = centres[rng.integers(0, 40, 300)] + 2.0 * rng.normal(size=(300, d))
        t0 = time.perf_counter()
        ours = eigenfaces(gallery, labels, probes)
        t1 = time.perf_counter()
        theirs = sklearn_eigenfaces(gallery, labels, probes)
        t2 = time.perf_counter()
        same = np.mean([a == b for a, b in zip(ours, theirs, strict=True)])
        print(
            f"N={n} D={d}: faceset {t1 - t0:.2f} s, scikit-learn {t2 - t1:.2f} s, "
            f"same identity for {same:.3f} of the probes"
        )


if __name__ == "__main__":
    main()
