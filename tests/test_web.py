"""faceset serve: the API (FastAPI's TestClient) and, where Chromium and Playwright are
installed, the page in a real headless browser."""

from __future__ import annotations

import dataclasses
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


def wait(client, job_id, timeout=600):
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
    shadowed, plain = preview(**side, shadows=True), preview(**side, shadows=False)
    assert np.array_equal(preview(**side), shadowed)  # as make: shadows under a given light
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
    images = [n for n in names if n.startswith("dataset/images/") and n.endswith(".png")]
    assert "dataset/images/metadata.csv" in names and len(images) == 6
    assert [j["id"] for j in client.get("/api/jobs").json()][-1] == job["id"]


def test_the_preview_without_a_light_is_lit_as_make_lights_the_view(client, synthetic, tmp_path):
    """No light given: the preview is lit by the photo's fitted light, as ``faceset make``
    lights a view without light columns (the same scene, dataset/chunk.py
    ``RenderSettings.scene``), not from the camera; its image is make's render of that view of
    the same face asset, up to make's coarse mesh and soft edge (the preview draws the full
    mesh)."""
    from faceset.dataset.asset import ASSET_FILE, FaceAsset
    from faceset.dataset.chunk import render_chunk
    from faceset.dataset.views import View
    from faceset.image.io import read_image
    from faceset.scene import DirectionalLight

    lamp = DirectionalLight(azimuth=50.0, elevation=15.0, intensity=(0.6, 0.6, 0.6))
    photo = synthetic_photo(
        synthetic, np.random.default_rng(11), size=256, pose=Pose(yaw=5.0), noise=0.0, light=lamp
    )
    pid = upload(client, photo, tmp_path)["id"]
    job = wait(client, client.post(f"/api/photos/{pid}/fit", json={"optimizer": "lm"}).json()["id"])
    assert job["status"] == "done", job["error"]
    (asset_path,) = (tmp_path / "data").rglob(ASSET_FILE)
    asset = FaceAsset.load(asset_path)
    fitted = asset.lighting.lights[0]
    assert abs(fitted.azimuth) > 20  # the side lamp was fitted (the camera is at 0)

    def decoded(png: bytes) -> np.ndarray:
        path = tmp_path / "decoded.png"
        path.write_bytes(png)
        return read_image(path).astype(float)

    def preview(**view):
        r = client.post(f"/api/photos/{pid}/preview", json={"yaw": 15, **view})
        assert r.status_code == 200
        return decoded(r.content)

    as_photographed = preview()
    given = {"light_azimuth": fitted.azimuth, "light_elevation": fitted.elevation}
    # a given light is one lamp (lights.ambient_share auto): from the fitted direction it
    # differs from the photo's own light by the split alone, and with the fitted split
    # (ambient_share null) not at all
    one_lamp = preview(**given, shadows=False)
    assert np.abs(one_lamp - as_photographed).mean() > 0.5
    default_settings = service_module.PREVIEW_SETTINGS
    service_module.PREVIEW_SETTINGS = dataclasses.replace(default_settings, ambient_share=None)
    try:
        assert np.array_equal(as_photographed, preview(**given, shadows=False))
    finally:
        service_module.PREVIEW_SETTINGS = default_settings
    from_camera = preview(light_azimuth=0, light_elevation=0, shadows=False)
    settings = dataclasses.replace(service_module.PREVIEW_SETTINGS, supersample=1)
    made = render_chunk(asset, [(0, View(yaw=15.0))], settings)
    make_image = decoded(made.files[made.rows[0]["file_name"]])
    assert make_image.shape == as_photographed.shape == (256, 256, 3)
    assert made.rows[0]["light_azimuth"] == pytest.approx(fitted.azimuth, abs=1e-4)
    near, far = np.abs(as_photographed - make_image), np.abs(from_camera - make_image)
    assert near.mean() < 0.1 and np.percentile(near, 99) <= 1.0  # 8-bit levels
    assert far.mean() > 3.0  # lit from the camera: another image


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


# -- hostile requests -------------------------------------------------------------------------

XSS = '<img src=x onerror="window.__xss = 1">'


def test_a_foreign_host_or_origin_or_a_missing_token_is_refused(tmp_path, synthetic, photo):
    app = create_app(tmp_path / "data", synthetic)
    good = api_client(app)
    record = upload(good, photo, tmp_path)
    assert good.get("/api/jobs").status_code == 200
    # DNS rebinding: a foreign name resolving to 127.0.0.1 reads nothing
    rebound = TestClient(app, base_url="http://attacker.example:8000")
    r = rebound.get("/api/jobs")
    assert r.status_code == 421 and "host name" in r.json()["error"]
    assert record["id"] not in rebound.get(f"/api/photos/{record['id']}").text
    # cross-site: a foreign Origin on a state-changing request, with or without the token
    for headers in ({"origin": "http://attacker.example"}, {"origin": "null"}):
        r = good.post("/api/photos", files={"file": ("a.png", b"x")}, headers=headers)
        assert r.status_code == 403 and "cross-site" in r.json()["error"]
        r = good.post(f"/api/photos/{record['id']}/fit", json={}, headers=headers)
        assert r.status_code == 403
    # no token (what a form on another site can send): refused, and nothing was queued
    tokenless = TestClient(app, base_url="http://127.0.0.1:8000")
    r = tokenless.post(f"/api/photos/{record['id']}/fit", json={"optimizer": "lm"})
    assert r.status_code == 403 and "token" in r.json()["error"]
    assert good.get("/api/jobs").json() == []
    # the page's own origin with the token is admitted; reading needs no token
    same = {"origin": "http://127.0.0.1:8000"}
    r = good.post("/api/photos", files={"file": ("a.png", b"x")}, headers=same)
    assert r.status_code == 400 and "not an image" in r.json()["error"]
    assert tokenless.get("/api/info").json()["token"] == app.state.token
    # localhost names the same loopback server
    assert TestClient(app, base_url="http://localhost:8000").get("/api/jobs").status_code == 200


def test_bodies_are_bounded_per_route(client, photo, tmp_path):
    record = upload(client, photo, tmp_path)
    url = f"/api/photos/{record['id']}/landmarks"
    big = b'{"landmarks": [' + b"[1.0, 2.0], " * 200_000 + b"[1, 2]]}"  # 2.4 MB of JSON
    r = client.put(url, content=big, headers={"content-type": "application/json"})
    assert r.status_code == 413 and r.json()["error"] == "the request body is larger than 1 MB"

    def chunks():  # no Content-Length: cut off while it streams
        for _ in range(40):
            yield b" " * 65536

    r = client.put(url, content=chunks(), headers={"content-type": "application/json"})
    assert r.status_code == 413 and "larger than 1 MB" in r.json()["error"]
    r = client.post(
        f"/api/photos/{record['id']}/datasets/spec",
        files={"file": ("spec.yaml", b"size: 64\n" + b"#" * (2 * 2**20))},
    )
    assert r.status_code == 413
    assert client.get(f"/api/photos/{record['id']}").status_code == 200  # still serving


def test_hostile_spec_files_are_refused_in_one_line(client, photo, tmp_path):
    from .test_spec_bounds import ALIAS_BOMB

    record = upload(client, photo, tmp_path)
    url = f"/api/photos/{record['id']}/datasets/spec"
    for name, text, expected in (
        ("bomb.yaml", ALIAS_BOMB, "aliases"),
        ("twice.yaml", "size: 64\nsize: 96\n", "duplicate key"),
        ("views.yaml", "views: [1, 2, x]\n", "views[0]"),
        ("many.yaml", "random: {count: 10000000}\n", "random.count"),
        ("bom.json", '\ufeff{"size": 1e400}', "size"),
    ):
        r = client.post(url, files={"file": (name, text.encode())})
        assert r.status_code == 400, (name, r.text)
        assert expected in r.json()["error"] and "\n" not in r.json()["error"], name
    assert client.get("/api/jobs").json() == []


def test_the_job_queue_is_capped(client, photo, tmp_path, monkeypatch):
    release = threading.Event()
    monkeypatch.setattr(service_module.Service, "_fit", lambda self, job: release.wait(30))
    record = upload(client, photo, tmp_path)
    url = f"/api/photos/{record['id']}/fit"
    codes = [client.post(url, json={"optimizer": "lm"}).status_code for _ in range(7)]
    assert codes == [200] * service_module.MAX_JOBS_WAITING + [429] * (
        7 - service_module.MAX_JOBS_WAITING
    )
    r = client.post(url, json={"optimizer": "lm"})
    assert "at most" in r.json()["error"]
    release.set()
    end = time.time() + 30
    while time.time() < end and client.post(url, json={}).status_code == 429:
        time.sleep(0.1)
    assert client.post(url, json={}).status_code in (200, 429)  # admitted again once drained
    assert len(client.get("/api/jobs").json()) > service_module.MAX_JOBS_WAITING


def test_uploads_no_job_uses_are_pruned(client, photo, tmp_path, monkeypatch):
    monkeypatch.setattr("faceset.web.store.KEEP_UNUSED_PHOTOS", 2)
    ids = [upload(client, photo, tmp_path)["id"] for _ in range(4)]
    kept = {p.name for p in (client.app.state.service.store.root / "photos").iterdir()}
    assert kept == set(ids[-2:])
    assert client.get(f"/api/photos/{ids[0]}").status_code == 404


def test_symbolic_links_in_the_data_folder_are_not_followed(client, photo, tmp_path):
    secret = tmp_path / "secret.txt"
    secret.write_text("the secret")
    record = upload(client, photo, tmp_path)
    store = client.app.state.service.store
    image = store.photo_dir(record["id"]) / "photo.png"
    image.unlink()
    image.symlink_to(secret)
    r = client.get(f"/api/photos/{record['id']}/image")
    assert r.status_code == 404 and "secret" not in r.text and "error" in r.json()
    # a folder linked into a dataset and a linked file are left out of what is listed
    out = tmp_path / "out"
    (out / "images").mkdir(parents=True)
    (out / "images" / "0.png").write_bytes(b"png")
    (out / "leak.txt").symlink_to(secret)
    (out / "etc").symlink_to(tmp_path, target_is_directory=True)
    assert [p.name for p in store.regular_files(out)] == ["0.png"]


def test_routing_errors_answer_in_the_documented_form(client):
    r = client.get("/no/such/page")
    assert r.status_code == 404 and r.json() == {"error": "no such page or API route"}
    r = client.delete("/api/jobs")
    assert r.status_code == 405 and "error" in r.json()


def test_spec_text_is_shown_as_text_in_the_gallery_in_chromium(tmp_path, synthetic, photo):
    """Stored XSS: an expression named like an HTML tag is shown as those characters."""
    if not CHROMIUM.exists():
        pytest.skip("needs Debian's chromium at /usr/bin/chromium (apt install chromium)")
    playwright = pytest.importorskip("playwright.sync_api", reason="needs playwright")
    import uvicorn

    app = create_app(tmp_path / "data", synthetic)
    client = api_client(app)
    record = upload(client, photo, tmp_path)
    spec = {
        **SMALL_SPEC,
        "poses": {"yaw": 0, "pitch": 0},
        "lights": {"azimuth": 0, "elevation": 0},
        "expressions": [{"name": XSS, "weights": {"jawOpen": 0.3}}],
    }
    job = wait(
        client,
        client.post(f"/api/photos/{record['id']}/datasets", json={"spec": spec}).json()["id"],
        timeout=600,
    )
    assert job["status"] == "done", job["error"]
    port = _free_port()
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="error"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    while not server.started:
        time.sleep(0.05)
    try:
        with playwright.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=str(CHROMIUM), args=FLAGS)
            page = browser.new_page()
            page.goto(f"http://127.0.0.1:{port}/")
            page.wait_for_function("state.info !== null")
            page.evaluate(f"state.datasetJob = '{job['id']}'; showGallery(true)")
            page.wait_for_selector("#gallery figcaption", state="attached")
            caption = page.text_content("#gallery figcaption")
            assert XSS in caption  # the characters, shown
            assert page.locator("#gallery figure img").count() == 1  # no injected element
            page.wait_for_timeout(300)
            assert page.evaluate("window.__xss") is None
            browser.close()
    finally:
        server.should_exit = True
        thread.join(timeout=10)


def test_a_dataset_job_says_it_is_fitting_before_its_first_image(
    client, photo, tmp_path, monkeypatch
):
    """While make fits the photo (held here once the fit is done) the job's progress names the
    step and the fit's stage, not a count of images; once rendering, the count."""
    from faceset.fitting.pipeline import Fitter

    release = threading.Event()
    real_fit = Fitter.fit

    def held_fit(self, *args, **kwargs):
        result = real_fit(self, *args, **kwargs)
        release.wait(60)
        return result

    monkeypatch.setattr(Fitter, "fit", held_fit)
    record = upload(client, photo, tmp_path)
    spec = {**SMALL_SPEC, "fits": 1}
    job = client.post(f"/api/photos/{record['id']}/datasets", json={"spec": spec}).json()
    try:
        end = time.time() + 60
        seen = {}
        # the stage shows at once, its step with the fit's first progress report
        while time.time() < end and not (seen.get("stage") == "fitting" and seen.get("step")):
            seen = client.get(f"/api/jobs/{job['id']}").json()["progress"]
            time.sleep(0.05)
        assert seen["stage"] == "fitting" and seen["step"] and "done" not in seen, seen
    finally:
        release.set()
    job = wait(client, job["id"])
    assert job["status"] == "done", job["error"]
    assert job["progress"] == {"stage": "rendering", "done": 6, "total": 6}
