"""A worker process killed (kill -9) during ``faceset make``: one line naming the lost chunk,
no BrokenProcessPool traceback, and the run resumes from the chunks written."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from faceset.image.io import write_image
from faceset.image.landmarks import write_landmarks
from faceset.model.npz import save_npz

from .synthetic_faces import synthetic_photo

REPO = Path(__file__).resolve().parents[1]


def _workers_of(pid: int) -> list[int]:
    """The multiprocessing workers among the children of ``pid`` (not its resource tracker)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        parent = int(stat.rsplit(")", 1)[1].split()[1])
        if parent == pid and "spawn_main" in cmdline and "resource_tracker" not in cmdline:
            found.append(int(entry.name))
    return found


def test_a_killed_worker_stops_make_with_one_line_and_the_run_resumes(tmp_path, synthetic):
    photo = synthetic_photo(synthetic, np.random.default_rng(2), size=160, noise=0.0)
    path = write_image(tmp_path / "in" / "face.png", photo.image)
    write_landmarks(path.with_suffix(".json"), photo.landmarks)
    model = save_npz(synthetic, tmp_path / "synthetic.npz")
    spec = tmp_path / "spec.yaml"
    spec.write_text(  # 8 chunks of 64 views: enough work for a worker to be killed in it
        f"size: 32\nsupersample: 1\nmodel: {model}\n"
        "poses: {yaw: {min: -30, max: 33, step: 1}, pitch: [-5, 0, 5, 10], roll: 0}\n"
        "lights: {azimuth: [0, 30], elevation: 0}\n"
        "fit: {optimizer: lm, shape_modes: 10, texture_size: 64}\n"
    )
    out = tmp_path / "out"
    command = [sys.executable, "-m", "faceset.cli", "-q", "make", str(path), "-o", str(out)]
    command += ["--spec", str(spec), "--workers", "2"]
    env = {**os.environ, "PYTHONPATH": str(REPO / "src"), "OMP_NUM_THREADS": "1"}
    run = subprocess.Popen(command, env=env, stderr=subprocess.PIPE, text=True)
    killed = None
    deadline = time.time() + 400
    while killed is None and run.poll() is None and time.time() < deadline:
        workers = _workers_of(run.pid)
        if len(workers) == 2:
            time.sleep(1.0)  # let them start on their chunks
            os.kill(workers[0], signal.SIGKILL)
            killed = workers[0]
        time.sleep(0.2)
    _, err = run.communicate(timeout=400)
    assert killed is not None, f"no worker to kill: {err}"
    assert run.returncode == 1, err
    assert "Traceback" not in err and "BrokenProcessPool" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("faceset: error: a worker process died")
    assert (
        "chunk" in lines[0] and "of face" in lines[0] and "run the same command again" in lines[0]
    )
    # the chunks written stay; the same command renders the rest
    again = subprocess.run(
        command[:-2] + ["--workers", "1"], env=env, capture_output=True, text=True, timeout=600
    )
    assert again.returncode == 0, again.stderr
    assert "made 512 images" in again.stdout
