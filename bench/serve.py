"""faceset serve: the live preview's latency (target <= 100 ms a 256 x 256 preview), through
the HTTP API (FastAPI's TestClient, no network), on the demo photo fitted with the default
model. Prints the median and 90th percentile over a sweep of the yaw slider and one of
the smile slider.

    python bench/serve.py [--count 40]
"""

from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=40)
    args = parser.parse_args()
    import skimage.data
    from fastapi.testclient import TestClient

    from faceset.image.io import encode_image
    from faceset.model.store import load_model
    from faceset.web.app import create_app
    from faceset.web.guard import TOKEN_HEADER

    app = create_app(tempfile.mkdtemp(), load_model())
    client = TestClient(app, base_url="http://127.0.0.1", headers={TOKEN_HEADER: app.state.token})
    photo = client.post(
        "/api/photos", files={"file": ("astronaut.png", encode_image(skimage.data.astronaut()))}
    )
    pid = photo.json()["id"]
    job = client.post(f"/api/photos/{pid}/fit", json={"optimizer": "lm"}).json()
    while client.get(f"/api/jobs/{job['id']}").json()["status"] not in ("done", "failed"):
        time.sleep(0.2)
    client.post(f"/api/photos/{pid}/preview", json={"yaw": 0})  # warm-up (asset load, JIT)
    # the yaw slider (one expression: the photo's frame is meshed on that head once), then the
    # smile slider (every step a new head to mesh the frame on)
    sweeps = {
        "yaw": [
            {"yaw": float(y), "expressions": {"smile": 0.5}}
            for y in np.linspace(-45, 45, args.count)
        ],
        "smile": [
            {"yaw": 30.0, "expressions": {"smile": float(w)}}
            for w in np.linspace(0.0, 1.0, args.count)
        ],
    }
    for slider, views in sweeps.items():
        times = []
        for view in views:
            start = time.perf_counter()
            # as the page asks by default: lit as photographed, no cast shadows
            r = client.post(f"/api/photos/{pid}/preview", json={"shadows": False, **view})
            times.append(time.perf_counter() - start)
            assert r.status_code == 200, r.text
        ms = 1000 * np.array(times)
        print(
            f"preview 256x256 over {args.count} {slider} steps: median {np.median(ms):.1f} ms, "
            f"90th percentile {np.percentile(ms, 90):.1f} ms, max {ms.max():.1f} ms "
            "(target <= 100)"
        )


if __name__ == "__main__":
    main()
