"""Hostile and careless inputs, every one run as a user would (the ``faceset`` command, or
requests to a running ``faceset serve``), each command in its own process. Prints one row a
case and the totals: cases, clean failures (a non-zero exit with one ``faceset: error:`` line,
or a web answer ``{"error": ...}`` with a 4xx status), tracebacks, crashes (killed by a
signal, or the server gone), the peak memory of any single input (the child's maximum
resident set, from wait4), and the p99 latency of a cheap request (``GET /api/info``) while
each web attack runs. Targets: 0 tracebacks, 0 crashes, peak <= 2 GB, cheap p99 < 1 s.

The corpus: the photos of ``../shared/data/bad-inputs`` when present; large photos made here
(12 MP without a face, 49 MP PNG of a face, 66 MP JPEG, a header declaring 1.6 gigapixels);
hostile specs; damaged model files; web attacks (foreign Host and Origin, no token, oversized
bodies, spec bombs, a flood of jobs, a 49 MP upload, a symbolic link in the data folder).

    python bench/hostile.py [--skip-photos] [--skip-web]
"""

from __future__ import annotations

import argparse
import io
import json
import os
import shutil
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import urllib.error
import urllib.request
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(REPO / "src"), "OMP_NUM_THREADS": "1"}
CLI = [sys.executable, "-m", "faceset.cli"]


@dataclass
class Outcome:
    group: str
    case: str
    kind: str  # ok, clean, traceback, crash
    peak_mb: float
    seconds: float
    detail: str


def run_command(group: str, case: str, argv: list[str], timeout: float = 600) -> Outcome:
    """One command in a child process; its peak memory (maximum resident set) as GNU time
    measures it for the command alone."""
    started = time.perf_counter()
    with tempfile.NamedTemporaryFile() as peak_file, tempfile.TemporaryFile() as err:
        command = ["/usr/bin/time", "-q", "-f", "%M", "-o", peak_file.name, *CLI, *argv]
        child = subprocess.Popen(command, env=ENV, stdout=subprocess.DEVNULL, stderr=err)
        try:
            child.wait(timeout)
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()
        err.seek(0)
        stderr = err.read().decode(errors="replace")
        text = Path(peak_file.name).read_text().split()
    seconds = time.perf_counter() - started
    peak = int(text[-1]) / 1024 if text and text[-1].isdigit() else float("nan")
    lines = [line for line in stderr.splitlines() if line.strip()]
    signalled = any(line.startswith("Command terminated by signal") for line in lines)
    lines = [line for line in lines if not line.startswith("Command ")]
    if "Traceback" in stderr:
        kind = "traceback"
    elif signalled or child.returncode < 0 or child.returncode in (137, 139):
        kind = "crash"
    elif child.returncode == 0:
        kind = "ok"
    else:
        errors = [line for line in lines if line.startswith("faceset: error:")]
        kind = "clean" if len(errors) == 1 else "traceback"
    detail = (lines[-1] if lines else f"exit {child.returncode}")[:110]
    return Outcome(group, case, kind, peak, seconds, detail)


# -- the corpus ---------------------------------------------------------------------------------


def astronaut_canvas(width: int, height: int) -> np.ndarray:
    import cv2
    from skimage import data

    canvas = np.full((height, width, 3), 128, np.uint8)
    side = height // 3
    face = cv2.resize(data.astronaut(), (side, side), interpolation=cv2.INTER_CUBIC)
    y, x = (height - side) // 2, (width - side) // 2
    canvas[y : y + side, x : x + side] = face
    return canvas


def photo_cases(work: Path) -> list[tuple[str, Path]]:
    from PIL import Image

    cases = []
    shared = next((p / "shared" for p in REPO.parents if (p / "shared" / "data").is_dir()), None)
    folder = shared / "data" / "bad-inputs" if shared else None
    if folder is not None and folder.is_dir():
        cases += [(p.name, p) for p in sorted(folder.iterdir()) if p.suffix != ".csv"]
    flat = np.full((3000, 4000, 3), 120, np.uint8)
    Image.fromarray(flat).save(work / "flat_12mp.jpg", quality=90)
    Image.fromarray(astronaut_canvas(7000, 7000)).save(work / "face_49mp.png")
    Image.fromarray(astronaut_canvas(11000, 6000)).save(work / "face_66mp.jpg", quality=90)
    bomb = Image.new("1", (40000, 40000))
    bomb.save(work / "bomb.png", optimize=True)
    cases += [(p.name, p) for p in (work / n for n in ("flat_12mp.jpg", "face_49mp.png"))]
    cases += [("face_66mp.jpg", work / "face_66mp.jpg"), ("bomb_40000.png", work / "bomb.png")]
    (work / "folder.jpg").mkdir()
    cases.append(("folder named .jpg", work / "folder.jpg"))
    return cases


ALIAS_BOMB = "\n".join(
    ['a: &a ["x","x","x","x","x","x","x","x","x"]']
    + [f"{b}: &{b} [{', '.join([f'*{a}'] * 9)}]" for a, b in zip("abcdefg", "bcdefgh", strict=True)]
    + ["size: *h"]
)
SPECS = {
    "random.count 1e7": "random: {count: 10000000}\n",
    "grid step 0.001": "poses: {yaw: {min: -90, max: 90, step: 0.001}}\n",
    "alias bomb": ALIAS_BOMB,
    "degrade.blur 1e9": "degrade: {blur: 1e9}\n",
    "fit.population 1e9": "fit: {population: 1e9}\n",
    "size 4096 x supersample 4": "size: 4096\nsupersample: 4\n",
    "size .nan": "size: .nan\n",
    "random.azimuth 1e308": "random: {count: 4, azimuth: [-1e308, 1e308]}\n",
    "views [1, 2, x]": "views: [1, 2, x]\n",
    "duplicate key": "size: 64\nsize: 128\n",
    "1 MB value": "size: " + "9" * 1_100_000 + "\n",
    "deep nesting": "size: " + "[" * 5000 + "]" * 5000 + "\n",
    "not yaml": "size: [1, 2\n",
}


def model_cases(work: Path) -> dict[str, Path]:
    vertices = np.random.default_rng(0).normal(size=(16, 3)).astype(np.float32)
    faces = np.array([[0, 1, 2, 2]] * 8, np.int32)
    good = {"neutral": vertices, "identity": np.zeros((2, 16, 3), np.float32), "faces": faces}
    cases = {}

    def npz(name, **arrays):
        path = work / f"{name}.npz"
        np.savez(path, **arrays)
        cases[name] = path

    np.savez(work / "pickle.npz", **{**good, "identity": np.array([{}], dtype=object)})
    cases["pickled object array"] = work / "pickle.npz"
    npz("empty npz")
    npz("faces with 3 columns", **{**good, "faces": faces[:, :3]})
    npz("NaN vertices", **{**good, "neutral": np.full((16, 3), np.nan, np.float32)})
    npz("inf modes", **{**good, "identity": np.full((2, 16, 3), np.inf, np.float32)})
    npz("UV index out of range", **good, uv=np.zeros((4, 2), np.float32), face_uv=faces + 50)
    npz("short landmark list", **good, landmarks68=np.arange(10, dtype=np.int32))
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        header, {"descr": "<f8", "fortran_order": False, "shape": (10**9, 3)}
    )
    with zipfile.ZipFile(work / "huge.npz", "w") as z:
        z.writestr("neutral.npy", header.getvalue())
    cases["header declaring 24 GB"] = work / "huge.npz"
    (work / "notzip.npz").write_bytes(b"PK\x03\x04 not really")
    cases["not a zip"] = work / "notzip.npz"
    for name, text in (
        ("OBJ face a/b", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf a/b 2 3\n"),
        ("OBJ NaN vertex", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n"),
    ):
        folder = work / name.replace(" ", "_").replace("/", "_") / "FaceXModel"
        folder.mkdir(parents=True)
        (folder / "generic_neutral_mesh.obj").write_text(text)
        (folder / "vertex_indices.json").write_text(json.dumps({"expressions": []}))
        cases[name] = folder.parent
    import h5py
    import scipy.io

    scipy.io.savemat(work / "bad.mat", {"shapeMU": np.zeros((17, 1)), "shapePC": np.zeros((5, 3))})
    cases["mat missing keys"] = work / "bad.mat"
    scipy.io.savemat(
        work / "odd.mat",
        {k: np.zeros((17, 1)) for k in ("shapeMU", "shapePC", "shapeEV", "texMU", "texPC", "texEV")}
        | {"tl": np.array([[1, 2, 3]])},
    )
    cases["mat wrong layout"] = work / "odd.mat"
    with h5py.File(work / "bad.h5", "w") as fh:
        fh["shape/model"] = np.zeros(3)
    cases["h5 wrong layout"] = work / "bad.h5"
    return cases


# -- the web attacks ----------------------------------------------------------------------------


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    def __init__(self, data: Path):
        self.data = data
        self.port = _free_port()
        self.base = f"http://127.0.0.1:{self.port}"
        argv = ["serve", "--data", str(data), "--model", "synthetic", "--port", str(self.port)]
        self.process = subprocess.Popen(CLI + argv, env=ENV, stderr=subprocess.PIPE, text=True)
        deadline = time.time() + 120
        while time.time() < deadline:
            try:
                self.token = self.request("GET", "/api/info")[1]["token"]
                return
            except OSError:
                time.sleep(0.3)
        raise SystemExit("the server did not start")

    def request(self, method, path, body=None, headers=None, timeout=120):
        request = urllib.request.Request(self.base + path, data=body, method=method)
        for key, value in (headers or {}).items():
            request.add_header(key, value)
        try:
            with urllib.request.urlopen(request, timeout=timeout) as response:
                raw = response.read()
                status = response.status
        except urllib.error.HTTPError as exc:
            raw, status = exc.read(), exc.code
        try:
            return status, json.loads(raw)
        except ValueError:
            return status, raw

    def peak_mb(self) -> float:
        for line in Path(f"/proc/{self.process.pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
        return float("nan")

    def alive(self) -> bool:
        return self.process.poll() is None

    def stop(self) -> str:
        self.process.send_signal(signal.SIGINT)
        try:
            _, err = self.process.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            self.process.kill()
            _, err = self.process.communicate()
        return err


def multipart(name: str, content: bytes) -> tuple[bytes, str]:
    boundary = "faceset-hostile-boundary"
    body = (
        (
            f'--{boundary}\r\nContent-Disposition: form-data; name="file"; filename="{name}"\r\n'
            f"Content-Type: application/octet-stream\r\n\r\n"
        ).encode()
        + content
        + f"\r\n--{boundary}--\r\n".encode()
    )
    return body, f"multipart/form-data; boundary={boundary}"


def web_attacks(server: Server, work: Path, photo_id: str):
    """(name, function) pairs; each function returns (status, answer) of its last request."""
    token = {"x-faceset-token": server.token}
    json_type = {"content-type": "application/json"}
    from PIL import Image

    big = io.BytesIO()
    Image.fromarray(np.full((7000, 7000, 3), 120, np.uint8)).save(big, format="PNG")

    def upload(name, content, extra=None):
        body, kind = multipart(name, content)
        return server.request(
            "POST", "/api/photos", body, {**token, "content-type": kind, **(extra or {})}
        )

    def spec_file(name, text):
        body, kind = multipart(name, text.encode())
        path = f"/api/photos/{photo_id}/datasets/spec"
        return server.request("POST", path, body, {**token, "content-type": kind})

    def flood():
        answers = [
            server.request(
                "POST",
                f"/api/photos/{photo_id}/fit",
                b'{"optimizer": "lm"}',
                {**token, **json_type},
            )
            for _ in range(200)
        ]
        refused = sum(status == 429 for status, _ in answers)
        return answers[-1][0], {"error": f"{refused} of 200 refused with 429"}

    def symlink():
        folder = server.data / "photos" / photo_id
        (folder / "photo.png").unlink()
        (folder / "photo.png").symlink_to("/etc/passwd")
        return server.request("GET", f"/api/photos/{photo_id}/image")

    landmarks = b'{"landmarks": [' + b"[1.0, 2.0], " * 1_700_000 + b"[1, 2]]}"
    many_views = json.dumps({"spec": {"views": [{"yaw": 0}] * 1_000_000}}).encode()
    return [
        (
            "foreign Host (DNS rebinding)",
            lambda: server.request("GET", "/api/jobs", headers={"host": "attacker.example"}),
        ),
        ("foreign Origin POST", lambda: upload("a.png", b"x", {"origin": "http://evil.example"})),
        (
            "POST without the token",
            lambda: server.request("POST", f"/api/photos/{photo_id}/fit", b"{}", json_type),
        ),
        (
            "20 MB landmarks body",
            lambda: server.request(
                "PUT", f"/api/photos/{photo_id}/landmarks", landmarks, {**token, **json_type}
            ),
        ),
        (
            "spec of 10^6 views (JSON)",
            lambda: server.request(
                "POST", f"/api/photos/{photo_id}/datasets", many_views, {**token, **json_type}
            ),
        ),
        ("alias bomb spec file", lambda: spec_file("bomb.yaml", ALIAS_BOMB)),
        ("random.count 1e7 spec file", lambda: spec_file("r.yaml", SPECS["random.count 1e7"])),
        ("200 fit requests", flood),
        ("49 MP PNG upload", lambda: upload("big.png", big.getvalue())),
        ("not an image upload", lambda: upload("notes.png", b"hello")),
        ("routing 404", lambda: server.request("GET", "/no/such/route")),
        ("symlink in the data folder", symlink),
    ]


def cheap_latencies(server: Server, stop: threading.Event, into: list) -> None:
    while not stop.is_set():
        started = time.perf_counter()
        try:
            server.request("GET", "/api/info", timeout=30)
            into.append(time.perf_counter() - started)
        except OSError:
            into.append(30.0)
        time.sleep(0.05)


def run_web(work: Path) -> list[Outcome]:
    from PIL import Image
    from skimage import data

    outcomes = []
    server = Server(work / "web-data")
    face = io.BytesIO()
    Image.fromarray(data.astronaut()).save(face, format="PNG")
    body, kind = multipart("astronaut.png", face.getvalue())
    status, record = server.request(
        "POST", "/api/photos", body, {"x-faceset-token": server.token, "content-type": kind}
    )
    assert status == 200, record
    for name, attack in web_attacks(server, work, record["id"]):
        latencies: list[float] = []
        stop = threading.Event()
        watcher = threading.Thread(target=cheap_latencies, args=(server, stop, latencies))
        watcher.start()
        started = time.perf_counter()
        try:
            status, answer = attack()
            detail = answer.get("error", "") if isinstance(answer, dict) else f"{len(answer)} bytes"
            kind = "clean" if 400 <= status < 500 and isinstance(answer, dict) else "ok"
            if status >= 500:
                kind = "traceback"
        except OSError as exc:
            status, detail, kind = 0, f"no answer: {exc}", "crash"
        seconds = time.perf_counter() - started
        time.sleep(0.3)
        stop.set()
        watcher.join()
        if not server.alive():
            kind, detail = "crash", "the server died"
        p99 = float(np.percentile(latencies, 99)) if latencies else float("nan")
        outcome = Outcome("web", name, kind, server.peak_mb(), seconds, f"{status} {detail}"[:90])
        outcome.p99 = p99
        outcomes.append(outcome)
        print(_row(outcome), flush=True)
    err = server.stop()
    if "Traceback" in err:
        outcomes.append(Outcome("web", "server log", "traceback", 0, 0, err.splitlines()[-1]))
    return outcomes


def _row(o: Outcome) -> str:
    p99 = f"{o.p99 * 1000:6.0f}" if hasattr(o, "p99") else "     -"
    case = f"{o.group:7} {o.case[:30]:30} {o.kind:9}"
    return f"{case} {o.peak_mb:7.0f} {o.seconds:6.1f} {p99}  {o.detail}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-photos", action="store_true")
    parser.add_argument("--skip-web", action="store_true")
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="faceset-hostile-"))
    outcomes: list[Outcome] = []
    print(f"{'group':7} {'case':30} {'outcome':9} {'peak MB':>7} {'s':>6} {'p99 ms':>6}  detail")
    try:
        fit = ["--model", "synthetic", "--optimizer", "lm", "--texture", "none"]
        if not args.skip_photos:
            for name, path in photo_cases(work):
                argv = ["-q", "fit", str(path), "-o", str(work / "fit"), *fit]
                o = run_command("photo", name, argv)
                outcomes.append(o)
                print(_row(o), flush=True)
        photo = work / "in" / "astronaut.png"
        photo.parent.mkdir()
        from skimage import data

        from faceset.image.io import write_image

        write_image(photo, data.astronaut())
        for name, text in SPECS.items():
            spec = work / "spec.yaml"
            spec.write_text(text)
            o = run_command(
                "spec",
                name,
                ["-q", "make", str(photo), "-o", str(work / "ds"), "--spec", str(spec)],
            )
            outcomes.append(o)
            print(_row(o), flush=True)
        for name, path in model_cases(work).items():
            o = run_command("model", name, ["models", "info", str(path)])
            outcomes.append(o)
            print(_row(o), flush=True)
        if not args.skip_web:
            outcomes += run_web(work)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    kinds = [o.kind for o in outcomes]
    web = [o.p99 for o in outcomes if hasattr(o, "p99")]
    print()
    print(
        f"cases {len(outcomes)}: ok {kinds.count('ok')}, clean failures {kinds.count('clean')}, "
        f"tracebacks {kinds.count('traceback')}, crashes {kinds.count('crash')}"
    )
    single = max((o.peak_mb for o in outcomes if o.group != "web"), default=0)
    served = max((o.peak_mb for o in outcomes if o.group == "web"), default=0)
    print(
        f"peak memory of a single input (a command): {single:.0f} MB; the server's: {served:.0f} MB"
    )
    if web:
        print(
            f"cheap request (GET /api/info) p99 during the web attacks: worst "
            f"{max(web) * 1000:.0f} ms, median over the attacks "
            f"{statistics.median(web) * 1000:.0f} ms"
        )


if __name__ == "__main__":
    main()
