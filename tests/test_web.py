"""faceset serve: the API (FastAPI's TestClient) and, where Chromium and Playwright are
installed, the page in a real headless browser."""

from __future__ import annotations

import io
import shutil
import socket
import threading
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("fastapi", reason="faceset serve needs the web extra (fastapi)")
from fastapi.testclient import TestClient  # noqa: E402

from faceset.image.io import encode_image  # noqa: E402
from faceset.image.landmarks import write_landmarks  # noqa: E402
from faceset.scene import Pose  # noqa: E402
from faceset.web import service as service_module  # noqa: E402
from faceset.web.app import create_app  # noqa: E402
from faceset.web.guard import TOKEN_HEADER  # noqa: E402

from .synthetic_faces import synthetic_photo  # noqa: E402

SMALL_SPEC = {
    "size": 48,
    "poses": {"yaw": [-20, 0, 20], "pitch": 0},
    "lights": {"azimuth": [0, 30], "elevation": 0},
    "fit": {"optimizer": "lm", "shape_modes": 10, "texture_size": 128},
}


@pytest.fixture(scope="module")
def photo(synthetic):
    return synthetic_photo(
        synthetic, np.random.default_rng(5), size=256, pose=Pose(yaw=5.0), noise=0.0
    )


def api_client(app, **headers) -> TestClient:
    """A client as the page is one: at the served address, with the session token."""
    return TestClient(
        app, base_url="http://127.0.0.1:8000", headers={TOKEN_HEADER: app.state.token, **headers}
    )


@pytest.fixture()
def client(tmp_path, synthetic):
    return api_client(create_app(tmp_path / "data", synthetic))


def wait(client, job_id, timeout=120):
    end = time.time() + timeout
    while time.time() < end:
        job = client.get(f"/api/jobs/{job_id}").json()
        if job["status"] in ("done", "failed", "interrupted"):
            return job
        time.sleep(0.1)
    raise AssertionError("the job did not finish")


def upload(client, photo, tmp_path):
    r = client.post("/api/photos", files={"file": ("face.png", encode_image(photo.image))})
    assert r.status_code == 200
    record = r.json()
    pts = tmp_path / "face.pts"
    write_landmarks(pts, photo.landmarks)
    r = client.post(
        f"/api/photos/{record['id']}/landmarks", files={"file": ("face.pts", pts.read_bytes())}
    )
    assert r.status_code == 200
    return r.json()


def test_upload_landmarks_fit_preview_and_dataset(client, photo, tmp_path):
    page = client.get("/")
    assert page.status_code == 200 and "faceset" in page.text
    assert client.get("/static/app.js").status_code == 200
    record = upload(client, photo, tmp_path)
    pid = record["id"]
    assert np.allclose(record["landmarks"], photo.landmarks, atol=0.01)
    # move one landmark and read it back in each format
    moved = np.array(record["landmarks"])
    moved[30] += (3.0, -2.0)
    r = client.put(f"/api/photos/{pid}/landmarks", json={"landmarks": moved.tolist()})
    assert np.allclose(r.json()["landmarks"][30], moved[30])
    pts = client.get(f"/api/photos/{pid}/landmarks.pts").text
    points = [line.split() for line in pts.splitlines()[3:71]]
    assert pts.startswith("version: 1")
    assert np.allclose(np.array(points, float)[30] - 1, moved[30], atol=0.01)  # .pts: 1-based
    assert client.get(f"/api/photos/{pid}/landmarks.json").status_code == 200
    assert (
        client.put(f"/api/photos/{pid}/landmarks", json={"landmarks": [[0, 0]]}).status_code == 400
    )
    # preview before a fit: a readable refusal
    r = client.post(f"/api/photos/{pid}/preview", json={"yaw": 10})
    assert r.status_code == 400 and "fit the photo first" in r.json()["error"]
    job = client.post(f"/api/photos/{pid}/fit", json={"optimizer": "lm"}).json()
    job = wait(client, job["id"])
    assert job["status"] == "done", job["error"]
    assert abs(job["result"]["yaw"] - 5.0) < 5 and job["result"]["psnr"] > 15
    assert len(job["progress"]["curve"]) > 3
    assert client.get(f"/api/photos/{pid}/fit/overlay.png").status_code == 200
    assert client.get(f"/api/photos/{pid}/fit/face.glb").content[:4] == b"glTF"
    # live preview: the image follows the yaw slider, quickly
    from faceset.image.io import read_image

    def preview(**view):
        r = client.post(f"/api/photos/{pid}/preview", json=view)
        assert r.status_code == 200 and r.headers["content-type"] == "image/png"
        path = tmp_path / "p.png"
        path.write_bytes(r.content)
        return read_image(path).astype(float)

    left, right = preview(yaw=-30), preview(yaw=30, expressions={"smile": 1.0})
    assert left.shape == (256, 256, 3) and np.abs(left - right).mean() > 3  # speed: bench/serve.py
    side = {"yaw": 20, "light_azimuth": 75}
    shadowed, plain = preview(**side, shadows=True), preview(**side)
    assert (shadowed <= plain + 1).all() and (shadowed < plain - 10).any()
    assert (
        client.post(f"/api/photos/{pid}/preview", json={"expressions": {"sneer": 1}}).status_code
        == 400
    )
    # a dataset in the background, then its gallery and its zip
    spec = {**SMALL_SPEC, "expressions": ["photo"]}  # the face as photographed (the form's box)
    job = client.post(f"/api/photos/{pid}/datasets", json={"spec": spec}).json()
    job = wait(client, job["id"])
    assert job["status"] == "done", job["error"]
    assert job["result"]["images"] == 6 and job["progress"]["done"] == 6
    rows = client.get(f"/api/jobs/{job['id']}/images").json()
    assert len(rows) == 6
    turned = client.get(f"/api/jobs/{job['id']}/images", params={"yaw": 20}).json()
    assert len(turned) == 2 and all(r["yaw"] == 20 for r in turned)
    assert {r["expression"] for r in rows} == {"photo"}
    image = client.get(f"/api/jobs/{job['id']}/images/{turned[0]['index']}.png")
    assert image.status_code == 200 and image.content[:4] == b"\x89PNG"
    archive = zipfile.ZipFile(io.BytesIO(client.get(f"/api/jobs/{job['id']}/dataset.zip").content))
    names = archive.namelist()
    assert (
        "dataset/metadata.csv" in names and sum(n.startswith("dataset/images/") for n in names) == 6
    )
    assert [j["id"] for j in client.get("/api/jobs").json()][-1] == job["id"]


def test_bad_uploads_give_readable_errors(client, monkeypatch):
    r = client.post("/api/photos", files={"file": ("notes.png", b"this is not an image")})
    assert r.status_code == 400 and "notes.png" in r.json()["error"]
    assert "Traceback" not in r.text
    r = client.post("/api/photos", files={"file": ("empty.png", b"")})
    assert r.status_code == 400 and "empty" in r.json()["error"]
    monkeypatch.setattr(service_module, "MAX_UPLOAD", 1000)
    monkeypatch.setattr("faceset.web.app.MAX_UPLOAD", 1000)
    r = client.post("/api/photos", files={"file": ("big.png", b"x" * 5000)})
    assert r.status_code == 400 and "larger than" in r.json()["error"]
    r = client.post("/api/photos", data={"nothing": "here"})
    assert r.status_code == 422 and r.json()["error"].startswith("bad request")


def test_no_route_serves_a_path_from_the_request(client, tmp_path):
    secret = tmp_path / "data" / "secret.txt"
    secret.write_text("secret")
    for url in (
        "/api/photos/..%2Fsecret.txt/image",
        "/api/photos/../secret.txt",
        "/api/photos/%2E%2E/image",
        "/api/jobs/..%2F..%2Fsecret.txt",
        "/api/jobs/0123/images/1.png",
        "/static/../data/secret.txt",
        "/api/photos/" + "a" * 32 + "/fit/..%2F..%2Fsecret.txt",
        "/api/photos/" + "a" * 32 + "/landmarks.exe",
    ):
        r = client.get(url)
        assert r.status_code in (404, 405), url
        assert "secret" not in r.text, url


def test_a_restart_keeps_finished_work_and_marks_running_jobs(tmp_path, synthetic, photo):
    data = tmp_path / "data"
    first = api_client(create_app(data, synthetic))
    record = upload(first, photo, tmp_path)
    store = first.app.state.service.store
    from faceset.dataset.spec import DatasetSpec

    store.save_job(
        {
            "id": "f" * 32,
            "kind": "dataset",
            "photo": record["id"],
            "status": "running",
            "created": 0,
            "progress": {},
            "error": None,
            "result": None,
            "spec": DatasetSpec.parse(SMALL_SPEC).data,
        }
    )
    second = api_client(create_app(data, synthetic))
    assert second.get(f"/api/photos/{record['id']}").json()["landmarks"] is not None
    job = second.get("/api/jobs/" + "f" * 32).json()
    assert job["status"] == "interrupted" and "resume" in job["error"]
    resumed = second.post(f"/api/jobs/{'f' * 32}/resume").json()
    assert resumed["status"] in ("queued", "running")
    job = wait(second, "f" * 32)
    assert job["status"] == "done" and job["result"]["images"] == 6
    r = second.post(f"/api/jobs/{'f' * 32}/resume")
    assert r.status_code == 400 and "interrupted or failed" in r.json()["error"]


# -- the page in a real browser ---------------------------------------------------------------

CHROMIUM = Path("/usr/bin/chromium")
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_the_page_end_to_end_in_chromium(tmp_path, synthetic):
    if not CHROMIUM.exists():
        pytest.skip("needs Debian's chromium at /usr/bin/chromium (apt install chromium)")
    playwright = pytest.importorskip("playwright.sync_api", reason="needs playwright")
    import skimage.data
    import uvicorn

    from faceset.image.io import write_image

    app = create_app(tmp_path / "data", synthetic)
    port = _free_port()
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="error"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    while not server.started:
        time.sleep(0.05)
    photo = write_image(tmp_path / "astronaut.png", skimage.data.astronaut())
    shots = Path(__file__).resolve().parents[1] / "bench-out" / "screenshots"
    shutil.rmtree(shots, ignore_errors=True)
    shots.mkdir(parents=True)
    try:
        with playwright.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=str(CHROMIUM), args=FLAGS)
            page = browser.new_page(viewport={"width": 1200, "height": 1600})
            page.goto(f"http://127.0.0.1:{port}/")
            page.set_input_files("#file", str(photo))
            page.wait_for_selector("#canvas circle", timeout=60_000)
            assert page.locator("#canvas circle").count() == 68
            page.screenshot(path=shots / "1-landmarks.png")
            # drag landmark 30 (the nose tip) and check that the server has it
            dot = page.locator("#canvas circle").nth(30)
            box = dot.bounding_box()
            x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
            before = app.state.service.store.photo(_photo_id(app))["landmarks"][30]
            page.mouse.move(x, y)
            page.mouse.down()
            page.mouse.move(x + 25, y + 10, steps=5)
            page.mouse.up()
            page.wait_for_timeout(500)
            after = app.state.service.store.photo(_photo_id(app))["landmarks"][30]
            assert after[0] > before[0] + 5
            page.select_option("#optimizer", "lm")
            page.click("#fit")
            page.wait_for_selector("#preview-section:not([hidden])", timeout=120_000)
            page.wait_for_function("document.querySelector('#preview').src.startsWith('blob:')")
            assert "PSNR" in page.inner_text("#fidelity")
            first = page.get_attribute("#preview", "src")
            page.screenshot(path=shots / "2-fitted.png")
            page.fill("#slider-yaw", "35")
            page.dispatch_event("#slider-yaw", "input")
            page.wait_for_function(f"document.querySelector('#preview').src !== '{first}'")
            assert page.get_attribute("#preview", "data-yaw") == "35"
            page.screenshot(path=shots / "3-preview-yaw35.png")
            for name, value in (
                ("yaw_min", "-20"),
                ("yaw_max", "20"),
                ("yaw_step", "20"),
                ("az_min", "0"),
                ("az_max", "0"),
                ("size", "64"),
            ):
                page.fill(f"#dataset-form [name={name}]", value)
            page.click("#make")
            page.wait_for_selector("#gallery figure", timeout=180_000)
            assert page.locator("#gallery figure").count() == 3
            page.select_option("#filter-yaw", "20")
            page.wait_for_function("document.querySelectorAll('#gallery figure').length === 1")
            page.screenshot(path=shots / "4-gallery.png")
            assert page.inner_text("#error") == ""
            browser.close()
    finally:
        server.should_exit = True
        thread.join(timeout=10)


def _photo_id(app) -> str:
    root = app.state.service.store.root / "photos"
    return next(p.name for p in root.iterdir())
