"""``faceset serve``: a local web page to correct landmarks, fit, preview poses and lights
live, make a dataset and browse it (FastAPI; the ``web`` extra)."""
