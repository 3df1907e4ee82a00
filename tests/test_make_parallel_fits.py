"""``faceset make``'s fits spread over processes (dataset/fit_processes.py): the same files as
the fits one after the other, a helper's error as the command's one line, and an interrupted
run that leaves no process behind and resumes to the same files."""

from __future__ import annotations

import json
import multiprocessing
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from faceset.dataset import make
from faceset.dataset.make import make_dataset
from faceset.dataset.reader import fit_folder
from faceset.dataset.spec import DatasetSpec
from faceset.image.io import write_image
from faceset.image.landmarks import write_landmarks
from faceset.model.npz import save_npz
from faceset.reconstruct.store import MAKE_KEY

from .synthetic_faces import synthetic_photo

REPO = Path(__file__).resolve().parents[1]
SPEC = {
    "size": 32,
    "supersample": 1,
    "poses": {"yaw": [-20, -10, 0, 10, 20], "pitch": 0},
    "lights": {"azimuth": [0], "elevation": 0},
    # de+lm (the default optimizer): the seeds give three different fits
    "fit": {"shape_modes": 10, "texture_size": 64, "population": 12, "generations": 4},
    "fits": 3,
}
TIMED = {"seconds", "detection_seconds"}  # fit.json's wall-clock figures differ run to run
DRAWN_TIMES = "learning_curve.png"  # names each stage's seconds


def _untimed(value):
    if isinstance(value, dict):
        return {k: _untimed(v) for k, v in value.items() if k not in TIMED}
    if isinstance(value, list):
        return [_untimed(v) for v in value]
    return value


def _files(out: Path) -> dict[str, object]:
    """Every file of a dataset folder but the learning curves: its bytes, a fit.json without
    its timings."""
    files = {}
    for path in sorted(out.rglob("*")):
        if path.is_file() and path.name != DRAWN_TIMES:
            name = str(path.relative_to(out))
            if path.name == "fit.json":
                files[name] = _untimed(json.loads(path.read_text()))
            else:
                files[name] = path.read_bytes()
    return files


@pytest.fixture(scope="module")
def photo(synthetic, tmp_path_factory):
    folder = tmp_path_factory.mktemp("photo")
    face = synthetic_photo(synthetic, np.random.default_rng(3), size=160)
    path = write_image(folder / "face.png", face.image)
    write_landmarks(path.with_suffix(".json"), face.landmarks)
    return path


@pytest.fixture(scope="module")
def sequential(synthetic, photo, tmp_path_factory):
    """The reference: the three fits one after the other in this process."""
    out = tmp_path_factory.mktemp("sequential") / "out"
    make_dataset(photo, out, DatasetSpec.parse(SPEC), synthetic, workers=1, quiet=True)
    return _files(out)


def _no_helpers_left() -> bool:
    return not [p for p in multiprocessing.active_children() if p.is_alive()]


def test_fits_in_two_processes_write_the_files_of_one_process(
    synthetic, photo, sequential, tmp_path
):
    fits = [sequential[f"fits/face/{k}fit.json"] for k in ("", "fit1/", "fit2/")]
    # the seeds differ, so the fits do: a fit written under another's folder would show
    assert fits[0]["scene"] != fits[1]["scene"] != fits[2]["scene"]
    out = tmp_path / "out"
    make_dataset(photo, out, DatasetSpec.parse(SPEC), synthetic, workers=2, quiet=True)
    parallel = _files(out)
    assert sorted(parallel) == sorted(sequential)
    differ = [name for name in sequential if parallel[name] != sequential[name]]
    assert differ == []
    assert _no_helpers_left()


def test_an_error_in_a_helper_is_one_line_and_a_failed_exit(synthetic, photo, tmp_path):
    model = save_npz(synthetic, tmp_path / "synthetic.npz")
    spec = tmp_path / "spec.yaml"
    spec.write_text(json.dumps({**SPEC, "model": str(model)}))
    out = tmp_path / "out"
    blocked = fit_folder(out, "face", 1)  # fit 1 is the helper's: its folder cannot be made
    blocked.parent.mkdir(parents=True)
    blocked.write_text("not a folder")
    command = [sys.executable, "-m", "faceset.cli", "-q", "make", str(photo), "-o", str(out)]
    command += ["--spec", str(spec), "--workers", "2"]
    env = {**os.environ, "PYTHONPATH": str(REPO / "src")}
    run = subprocess.run(command, env=env, capture_output=True, text=True, timeout=600)
    assert run.returncode == 1, run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("faceset: error: "), run.stderr
    assert "fit1" in lines[0], lines[0]
    # fits 0 and 2 (this process's) were written and keyed; nothing of fit 1 was
    assert all((fit_folder(out, "face", k) / MAKE_KEY).is_file() for k in (0, 2))
    assert blocked.read_text() == "not a folder"


def test_an_interrupted_run_stops_its_helper_and_resumes_to_the_same_files(
    synthetic, photo, sequential, tmp_path, monkeypatch
):
    out = tmp_path / "out"
    spec = DatasetSpec.parse(SPEC)
    real = make._fit_asset

    def interrupted(*args, **kwargs):
        real(*args, **kwargs)
        raise KeyboardInterrupt  # Ctrl-C once this process's fit 0 is written

    monkeypatch.setattr(make, "_fit_asset", interrupted)
    with pytest.raises(KeyboardInterrupt):
        make_dataset(photo, out, spec, synthetic, workers=2, quiet=True)
    assert _no_helpers_left()
    assert not [p for p in out.rglob("*") if ".tmp" in p.name]  # no half-written file
    assert not (fit_folder(out, "face", 0) / MAKE_KEY).exists()  # not marked done
    monkeypatch.setattr(make, "_fit_asset", real)
    make_dataset(photo, out, spec, synthetic, workers=2, quiet=True)
    assert _files(out) == sequential


def test_a_killed_helper_is_one_line_and_the_run_resumes(synthetic, photo, sequential, tmp_path):
    import signal
    import time

    from .test_worker_death import _workers_of

    model = save_npz(synthetic, tmp_path / "synthetic.npz")
    spec = tmp_path / "spec.yaml"
    spec.write_text(json.dumps({**SPEC, "model": str(model)}))
    out = tmp_path / "out"
    command = [sys.executable, "-m", "faceset.cli", "-q", "make", str(photo), "-o", str(out)]
    command += ["--spec", str(spec), "--workers", "2"]
    env = {**os.environ, "PYTHONPATH": str(REPO / "src")}
    run = subprocess.Popen(command, env=env, stderr=subprocess.PIPE, text=True)
    killed, deadline = None, time.time() + 300
    while killed is None and run.poll() is None and time.time() < deadline:
        helpers = _workers_of(run.pid)  # the first spawned child is the fit helper
        if helpers:
            os.kill(helpers[0], signal.SIGKILL)
            killed = helpers[0]
        time.sleep(0.05)
    _, err = run.communicate(timeout=600)
    assert killed is not None, err
    assert run.returncode == 1, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "the process fitting fit 1 of face died" in lines[0], err
    assert "run the same command again" in lines[0]
    again = subprocess.run(command, env=env, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr
    named = {"spec.yaml", "README.md"}  # they name the model file, which the reference had not
    resumed = {name: data for name, data in _files(out).items() if name not in named}
    assert resumed == {name: data for name, data in sequential.items() if name not in named}
