"""``faceset validate``: the dissertation's recognition experiment (eigenfaces, sec 5.2.5 and
6.4.2) with a modern recogniser beside it (dlib's 128-D embeddings), identity preservation of
the synthetic images, and the fit's fidelity at the input view."""
