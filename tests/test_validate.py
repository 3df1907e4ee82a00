"""faceset validate: the protocol's counting, splits and report, on hand-made cases and on a
small synthetic set (synthetic-model identities rendered at known poses)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml

import faceset
from faceset.dataset.spec import DatasetSpec
from faceset.errors import FacesetError
from faceset.image.io import write_image
from faceset.image.landmarks import write_landmarks
from faceset.scene import Pose
from faceset.validate.experiment import gap_closed
from faceset.validate.labels import RealImage, condition_bin, read_labels, split
from faceset.validate.recognition import accuracy_by_bin, eigenfaces, leave_one_out, nearest
from faceset.validate.report import ambient_line, write_report

from .synthetic_faces import synthetic_photo


def test_accuracy_counts_by_bin():
    predicted = ["a", "b", "b", "a", "c", "c"]
    truth = ["a", "a", "b", "a", "c", "b"]
    bins = ["0", "0", "0-15", "0-15", "15-30", "15-30"]
    counts = accuracy_by_bin(predicted, truth, bins)
    assert counts == {"overall": [4, 6], "0": [1, 2], "0-15": [2, 2], "15-30": [1, 2]}


def test_gap_closed_is_c_minus_a_over_d_minus_a():
    table = {"frontal": {"x": [2, 10]}, "controlled": {"x": [8, 10]}, "real": {"x": [10, 10]}}
    assert gap_closed(table, "x") == pytest.approx((0.8 - 0.2) / (1.0 - 0.2))
    from faceset.validate.report import _percent

    level = {"frontal": {"x": [9, 10]}, "controlled": {"x": [8, 10]}, "real": {"x": [9, 10]}}
    assert _percent(gap_closed(level, "x"), "no gap") == "no gap"  # real training no better
    assert _percent(gap_closed(table, "x"), "no gap") == "75.0%"


def test_nearest_neighbour_and_eigenfaces_on_clusters():
    rng = np.random.default_rng(0)
    centres = rng.normal(size=(3, 40))
    gallery = np.concatenate([c + 0.05 * rng.normal(size=(4, 40)) for c in centres])
    labels = [n for n in "abc" for _ in range(4)]
    probes = centres + 0.05 * rng.normal(size=(3, 40))
    assert nearest(gallery, labels, probes) == ["a", "b", "c"]
    assert eigenfaces(gallery, labels, probes) == ["a", "b", "c"]


def test_leave_one_out_never_matches_the_probe_itself():
    # each vector's twin is itself: with the probe in its own gallery every answer would be
    # right; without it, the lone "c" must be answered by its nearest other vector ("a")
    vectors = np.array([[0.0, 0.0], [0.0, 0.1], [5.0, 5.0], [5.0, 5.1], [0.3, 0.0]])
    labels = ["a", "a", "b", "b", "c"]
    assert leave_one_out(nearest, vectors, labels, [0, 2, 4]) == ["a", "b", "a"]


def test_split_takes_the_most_frontal_input_and_never_tests_it():
    images = [
        RealImage(f"p{i}", "x", yaw=y, pitch=p)
        for i, (y, p) in enumerate([(30, 0), (0, 15), (0, 0), (60, 0), (-15, 0)])
    ]
    frontal, tests = split(images, "pose", max_yaw=45)["x"]
    assert frontal.path == "p2"
    assert [t.path for t in tests] == ["p0", "p1", "p4"]  # yaw 60 is beyond max_yaw
    assert condition_bin("pose", (-15, 0)) == "0-15" and condition_bin("pose", (0, 15)) == "0"
    assert condition_bin("pose", (30.0, 0)) == "15-30"
    assert condition_bin("light", (-50, 10)) == "40-60"


def test_labels_with_the_development_data_columns(tmp_path):
    for name in ("a.png", "b.png", "c.png"):
        (tmp_path / name).write_bytes(b"x")
    (tmp_path / "labels.csv").write_text(
        "path,subject,light_azimuth_deg,light_elevation_deg,is_ambient\n"
        "a.png,s1,0,0,0\nb.png,s1,-50,10,0\nc.png,s1,0,0,1\n"
    )
    images, factor = read_labels(tmp_path / "labels.csv", tmp_path)
    assert factor == "light" and [im.light_azimuth for im in images] == [0, -50, 0]
    assert [im.ambient_only for im in images] == [False, False, True]
    frontal, tests = split(images, "light")["s1"]  # the ambient image is neither
    assert frontal.path.name == "a.png" and [t.path.name for t in tests] == ["b.png"]
    (tmp_path / "bad.csv").write_text("path,yaw\na.png,0\n")
    with pytest.raises(FacesetError, match="no identity column"):
        read_labels(tmp_path / "bad.csv", tmp_path)
    (tmp_path / "both.csv").write_text("path,subject,yaw,light_azimuth\na.png,s,0,0\n")
    with pytest.raises(FacesetError, match="not both"):
        read_labels(tmp_path / "both.csv", tmp_path)


def _labelled_set(root: Path, synthetic, size: int, columns: list[str], photos) -> Path:
    """Two synthetic identities, ann and bea, one photo of each per entry of ``photos``
    ((label values, Pose, DirectionalLight or None), the first the input, with its landmarks
    beside it), and labels.csv: path, subject, ``columns`` and the face box."""
    rows = []
    for person, seed in (("ann", 1), ("bea", 2)):
        for k, (values, pose, light) in enumerate(photos):
            rng = np.random.default_rng(seed)  # the same identity in every photo
            photo = synthetic_photo(synthetic, rng, size=size, pose=pose, noise=0.0, light=light)
            name = f"{person}/{person}_{k}.png"
            write_image(root / name, photo.image)
            if k == 0:
                write_landmarks((root / name).with_suffix(".pts"), photo.landmarks)
            lo, hi = photo.landmarks.min(0), photo.landmarks.max(0)
            (cx, cy), (w, h) = (lo + hi) / 2, hi - lo
            rows.append([name, person, *values, cx, cy, w, h])
    with open(root / "labels.csv", "w", newline="") as fh:
        out = csv.writer(fh)
        out.writerow(
            [
                "path",
                "subject",
                *columns,
                "face_center_x",
                "face_center_y",
                "face_width",
                "face_height",
            ]
        )
        out.writerows(rows)
    return root


@pytest.fixture(scope="module")
def synthetic_set(tmp_path_factory, synthetic):
    """Two synthetic identities, each photographed at yaw 0 (with landmarks beside it, the
    input) and at yaw -20, 20 and 40 (the test images), with face boxes in the labels."""
    photos = [((yaw, 0), Pose(yaw=yaw), None) for yaw in (0, -20, 20, 40)]
    return _labelled_set(
        tmp_path_factory.mktemp("real"), synthetic, 192, ["pan_deg", "tilt_deg"], photos
    )


DRAWN_SPEC = {
    "size": 64,
    "fits": 1,
    # a short Differential Evolution: the seed decides its start, so each draw its own fit
    "fit": {"optimizer": "de+lm", "population": 6, "generations": 2, "shape_modes": 10},
    "poses": {"yaw": [60]},  # the protocol's: ignored
    "lights": {"azimuth": [30], "specular": "fitted"},  # the light grid ignored, the rest kept
}


@pytest.fixture(scope="module")
def drawn(tmp_path_factory, synthetic_set, synthetic):
    """A pose experiment of three draws on the synthetic set, every image file read recorded
    (PIL's open, which image/io.read_image goes through) with whether the synthetic sets were
    being made then."""
    from PIL import Image

    from faceset.image import io
    from faceset.validate import experiment

    out = tmp_path_factory.mktemp("drawn") / "out"
    reads, making = [], []
    mp = pytest.MonkeyPatch()
    original_open, original_make = io.Image.open, experiment.make_dataset

    def recording_open(path, *args, **kwargs):
        reads.append((Path(path).resolve(), bool(making)))
        return original_open(path, *args, **kwargs)

    def recording_make(*args, **kwargs):
        making.append(True)
        try:
            return original_make(*args, **kwargs)
        finally:
            making.pop()

    mp.setattr(io.Image, "open", recording_open)
    mp.setattr(experiment, "make_dataset", recording_make)
    try:
        results = experiment.run_validation(
            synthetic_set,
            synthetic_set / "labels.csv",
            out,
            synthetic,
            DRAWN_SPEC,
            quiet=True,
            draws=3,
        )
    finally:
        mp.undo()
    assert Image.open is original_open
    return results, out, reads


def test_the_experiment_end_to_end(drawn):
    from faceset.validate.experiment import JITTER

    results, out, _ = drawn
    assert results["factor"] == "pose" and results["identities"] == ["ann", "bea"]
    # the product defaults: nothing about the light but the user's own option
    assert results["spec"]["lights"] == {"specular": "fitted"}
    made = yaml.safe_load((out / "draw0/synthetic/controlled/spec.yaml").read_text())
    assert made["lights"]["shadows"] == "auto" and made["lights"]["relative"] is False
    assert made["framing"] == "auto" and made["glasses"] == "worn"
    assert made["lights"]["ambient_share"] == "auto"
    assert all("light_azimuth" not in row for row in made["views"])  # lit as photographed
    changes = {key: why for key, _, why in results["changes"]}
    assert changes["lights.specular"] == "--spec" and changes["fits"] == "--spec"
    assert changes["views"].startswith("the protocol")
    assert changes["fit.seed"].startswith("the draw")  # draw 0: view seed 0, the default's
    assert "seed" not in changes
    assert not {"framing", "glasses", "lights.shadows", "background.relit"} & set(changes)
    # every real image's face: by its labelled box, a detector or (none found) the whole image
    assert sum(results["real_faces_found_by"].values()) == 2 * 4
    for draw in results["draws"]:
        for rec in ("eigenfaces", "embedding"):
            table = draw["parts"]["all"]["recognition"][rec]
            for training in ("frontal", "uncontrolled", "controlled", "real"):
                assert table[training]["overall"][1] == 6  # 2 identities x 3 test images
                assert "0-15" not in table[training]
                assert table[training]["15-30"][1] == 4 and table[training]["30-45"][1] == 2
            per = draw["parts"]["all"]["per_identity"][rec]["real"]
            assert per["ann"][1] == per["bea"][1] == 3
        # the controlled set: the 3 test poses, each a cluster of 1 + JITTER, per identity
        within = draw["identity"]["within_same_person"]
        assert within["overall"][1] == 2 * 3 * (1 + JITTER)
        assert draw["identity"]["matched_ratio"]["overall"][1] == 6
        pose = draw["pose_estimator"]
        assert pose["samples"] == {"R": 8, "S": 2 * 3 * (1 + JITTER)}
        assert set(pose["mae"]) == {"R", "S", "S+R"}
        assert set(pose["bias_by_yaw"]["S"]) == {"-20", "20", "40", "0"}  # the test yaws
        assert set(pose["bias_by_yaw"]) == {"R", "S", "S+R", "R on S"}
    assert results["halves"] == {}  # two identities: no half of two
    labels = out / "draw0/synthetic/controlled/images/metadata.csv"
    with open(labels) as fh:
        yaws = {float(r["yaw"]) for r in csv.DictReader(fh) if r["identity"] == "ann"}
    assert {-20.0, 20.0, 40.0} <= yaws
    # no test photo was used as an input
    inputs = sorted(p.name for p in (out / "inputs").iterdir())
    assert inputs == ["ann.png", "ann.pts", "bea.png", "bea.pts"]
    report = write_report(results, out)
    text = report.read_text()
    assert "gap closed" in text and "(d) real (leave-one-out)" in text
    assert "mean ± spread of 3 draws" in text and '`lights.specular`: `"fitted"` (--spec)' in text
    assert "How the real images' landmarks were found" in text
    assert "real test photos within 0.6 of the input" in text
    assert "head-pose estimator" in text and "Mean signed error" in text
    software = results["software"]
    assert software["numpy"] == np.__version__ and software["faceset"] == faceset.__version__
    assert f"numpy {np.__version__}" in text
    for plot in ("accuracy_eigenfaces.png", "subjects_embedding.png", "identity.png"):
        assert (out / plot).stat().st_size > 1000
    assert json.loads((out / "results.json").read_text())["factor"] == "pose"


def test_three_draws_come_from_three_distinct_fits_and_are_averaged(drawn):
    """Each draw its own fit seed (and view seed), so its own fitted face; the summary's mean
    and spread are those of the draws' rates."""
    from faceset.dataset.asset import ASSET_FILE, FaceAsset
    from faceset.validate.experiment import gap_closed

    results, out, _ = drawn
    draws = results["draws"]
    assert [d["fit_seeds"] for d in draws] == [[0], [1], [2]]
    assert [d["seed"] for d in draws] == [0, 1, 2]
    fits = [out / f"draw{k}/synthetic/controlled/fits/ann" for k in range(3)]
    assert all(FaceAsset.load(f / ASSET_FILE).fit == 0 for f in fits)  # each draw's own fit
    # three distinct fits: the seeded stages of each reach their own costs
    costs = [[s["cost"] for s in json.loads((f / "fit.json").read_text())["stages"]] for f in fits]
    for i, j in ((0, 1), (0, 2), (1, 2)):
        assert not np.allclose(costs[i][1:], costs[j][1:], rtol=1e-6)
    assert [json.loads((f / "make.json").read_text())["fit"]["seed"] for f in fits] == [0, 1, 2]
    jitter = []
    for k in range(3):
        rows = pq.read_table(out / f"draw{k}/synthetic/controlled/manifest.parquet").to_pylist()
        jitter.append([r["yaw"] for r in rows if r["kind"] == "jitter"])
    assert jitter[0] != jitter[1] and jitter[1] != jitter[2]  # three draws of the views
    summary = results["summary"]["parts"]["all"]["eigenfaces"]
    for training in ("controlled", "uncontrolled"):
        counts = [d["parts"]["all"]["recognition"]["eigenfaces"][training] for d in draws]
        values = [c["overall"][0] / c["overall"][1] for c in counts]
        mean, spread, n = summary[training]["overall"]
        assert n == 3 and mean == pytest.approx(np.mean(values))
        assert spread == pytest.approx(np.std(values, ddof=1))
    gaps = [gap_closed(d["parts"]["all"]["recognition"]["eigenfaces"], "overall") for d in draws]
    np.testing.assert_allclose(summary["gap_closed"]["overall"][0], np.mean(gaps))
    maes = [d["pose_estimator"]["mae"]["S"] for d in draws]
    assert results["summary"]["pose_estimator"]["S"][0] == pytest.approx(np.mean(maes))


def test_no_test_image_is_read_while_making_the_synthetic_set(drawn, synthetic_set):
    """The synthetic images come from the input photos alone: while validate makes them,
    no test image (nor any real image but the input photos' copies) is opened."""
    _, out, reads = drawn
    with open(synthetic_set / "labels.csv") as fh:
        real = {(synthetic_set / r["path"]).resolve() for r in csv.DictReader(fh)}
    inputs = {p.resolve() for p in (out / "inputs").glob("*.png")}
    while_making = {path for path, making in reads if making}
    assert inputs <= while_making  # the reader was instrumented: the inputs were read
    assert not while_making & real  # no real image, not even an input's original
    assert all(out.resolve() in path.parents for path in while_making)
    # outside the making the test images were read (to recognise them), as they must be
    assert real <= {path for path, making in reads if not making}


def test_a_light_experiment_end_to_end(tmp_path, synthetic):
    """Two synthetic identities under a frontal lamp (the input), lamps at -50, 50 and 100
    degrees (the tests) and one with the lamp off, and a stray image of another size: the test
    images take the input photo's landmarks, the stray one is left out with a note, the
    synthetic images are lit from the tests' directions at the input's pose, with nothing
    measured on the test images (no ambient share) and the fit not told the input's lamp."""
    from faceset.scene import DirectionalLight
    from faceset.validate.experiment import INPUT_LANDMARKS, run_validation

    lamps = ((0, 0, 0.6), (-50, 0, 0.6), (50, 0, 0.6), (100, 10, 0.6), (0, 0, 0.0))
    photos = [
        (
            (azimuth, elevation, int(strength == 0)),
            Pose(yaw=0.0),
            DirectionalLight(azimuth=azimuth, elevation=elevation, intensity=(strength,) * 3),
        )
        for azimuth, elevation, strength in lamps
    ]
    _labelled_set(
        tmp_path, synthetic, 160, ["light_azimuth_deg", "light_elevation_deg", "is_ambient"], photos
    )
    write_image(tmp_path / "ann/odd.png", np.full((90, 120, 3), 40, np.uint8))
    with open(tmp_path / "labels.csv", "a") as fh:
        fh.write("ann/odd.png,ann,20,0,0,,,,\n")
    fit = {"optimizer": "lm", "shape_modes": 10, "texture_size": 128}
    spec = {"size": 64, "fits": 1, "fit": fit}
    results = run_validation(
        tmp_path,
        tmp_path / "labels.csv",
        tmp_path / "out",
        synthetic,
        spec,
        quiet=True,
        recognisers=("eigenfaces",),
        draws=1,
    )
    assert results["factor"] == "light"
    assert results["real_faces_found_by"] == {INPUT_LANDMARKS: 6, "labelled": 2}
    assert len(results["skipped"]) == 1 and results["skipped"][0].startswith("odd.png: 120x90")
    table = results["draws"][0]["parts"]["all"]["recognition"]["eigenfaces"]
    for training in ("frontal", "uncontrolled", "controlled", "real"):
        assert table[training]["overall"][1] == 6  # 2 identities x 3 lamps, not the odd one
        assert table[training]["40-60"][1] == 4 and table[training]["80-100"][1] == 2
    assert results["ambient"] is None and results["variants"] == {}
    made = results["spec"]
    assert made["fit"] == spec["fit"] and "lights" not in made  # the fit's own light, as in make
    assert made["poses"] == {"relative": True}  # the protocol: the input photo's pose
    rows = pq.read_table(tmp_path / "out/draw0/synthetic/controlled/manifest.parquet").to_pylist()
    lit = {round(r["light_azimuth"]) for r in rows if r["kind"] == "controlled"}  # base views
    assert lit == {-50, 50, 100}
    text = write_report(results, tmp_path / "out").read_text()
    assert "Real images left out: odd.png: 120x90" in text
    assert "`poses.relative`: `true` (the protocol" in text


def test_an_eigenfaces_run_computes_no_descriptor(tmp_path, synthetic_set, synthetic, monkeypatch):
    """``recognisers=("eigenfaces",)``: the same protocol and counts, no dlib descriptor
    computed (the quick run to try a change), and a report that says what was not measured."""
    from faceset.validate import faces
    from faceset.validate.experiment import run_validation

    def no_descriptor(*args, **kwargs):
        raise AssertionError("a descriptor was computed")

    monkeypatch.setattr(faces, "face_descriptor", no_descriptor)
    spec = {
        "size": 64,
        "fits": 1,
        "fit": {"optimizer": "lm", "shape_modes": 10, "texture_size": 128},
    }
    results = run_validation(
        synthetic_set,
        synthetic_set / "labels.csv",
        tmp_path / "out",
        synthetic,
        spec,
        quiet=True,
        recognisers=("eigenfaces",),
        draws=1,
    )
    (draw,) = results["draws"]
    assert list(draw["parts"]["all"]["recognition"]) == ["eigenfaces"] and "identity" not in draw
    table = draw["parts"]["all"]["recognition"]["eigenfaces"]
    assert table["controlled"]["overall"][1] == 6 and table["real"]["30-45"][1] == 2
    text = write_report(results, tmp_path / "out").read_text()
    assert "## Recognition: eigenfaces" in text and "## Recognition: embedding" not in text
    assert "mean ± spread of 1 draws" in text
    assert "Not measured: this run used only eigenfaces." in text
    assert (tmp_path / "out/accuracy_eigenfaces.png").is_file()
    assert not (tmp_path / "out/identity.png").exists()


def _face_marks(x0: float, x1: float, y0: float, y1: float) -> np.ndarray:
    """68 landmarks spanning the box, the nose line (27-30) at its middle."""
    marks = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]] * 17, float)
    marks[27:31] = [(x0 + x1) / 2, (y0 + y1) / 2]
    return marks


def test_the_ambient_share_comes_from_the_ambient_only_images(tmp_path):
    """Without side-lit images: each identity's ambient-only image over its input photo,
    inside the input's landmark hull (pixels outside it do not count), the median."""
    from faceset.validate.experiment import ambient_share
    from faceset.validate.faces import Face

    marks = _face_marks(20, 80, 20, 80)
    splits, ambient, real = {}, [], {}
    for identity, share in (("p", 0.02), ("q", 0.04), ("r", 0.3)):
        photo = np.full((100, 100, 3), 200, np.uint8)
        dim = np.full_like(photo, round(200 * share))
        dim[:10] = 255  # outside the hull: ignored
        write_image(tmp_path / f"{identity}.png", photo)
        write_image(tmp_path / f"{identity}_ambient.png", dim)
        frontal = RealImage(tmp_path / f"{identity}.png", identity)
        splits[identity] = (frontal, [])
        ambient.append(RealImage(tmp_path / f"{identity}_ambient.png", identity, ambient_only=True))
        real[frontal.path] = Face(np.zeros(1), np.zeros(128), marks)
    measured = ambient_share(splits, ambient, real)
    assert measured["method"] == "ambient-only images"
    assert measured["per_identity"]["p"] == pytest.approx(0.02, abs=0.003)
    assert measured["share"] == pytest.approx(0.04, abs=0.003)  # the median
    assert ambient_share(splits, [], real) is None


def test_the_ambient_share_is_what_the_unlit_cheek_gets(tmp_path):
    """With images lit from 90 degrees or more to the side: the darker cheek of each over the
    same cheek of the input photo (median over the images, then over identities); lights
    nearer the front and the lit cheek do not count; the ambient-only images give the room."""
    from faceset.validate.experiment import ambient_share
    from faceset.validate.faces import Face

    marks = _face_marks(20, 80, 20, 80)
    splits, ambient, real = {}, [], {}
    for identity, unlit in (("p", 0.05), ("q", 0.07), ("r", 0.2)):
        photo = np.full((100, 100, 3), 200, np.uint8)
        write_image(tmp_path / f"{identity}.png", photo)
        tests = []
        for k, (azimuth, share) in enumerate(((100, unlit), (-120, unlit), (30, 0.01))):
            side = photo.copy()
            side[:, : 50 if azimuth > 0 else 100] = round(200 * share)  # the unlit cheek
            side[:, 50 if azimuth > 0 else 100 :] = 255  # the lit one
            write_image(tmp_path / f"{identity}_{k}.png", side)
            tests.append(
                RealImage(tmp_path / f"{identity}_{k}.png", identity, light_azimuth=azimuth)
            )
        write_image(tmp_path / f"{identity}_ambient.png", np.full_like(photo, 2))
        ambient.append(RealImage(tmp_path / f"{identity}_ambient.png", identity, ambient_only=True))
        frontal = RealImage(tmp_path / f"{identity}.png", identity)
        splits[identity] = (frontal, tests)
        real[frontal.path] = Face(np.zeros(1), np.zeros(128), marks)
    measured = ambient_share(splits, ambient, real)
    assert measured["method"] == "unlit side"
    assert measured["per_identity"]["p"] == pytest.approx(0.05, abs=0.003)
    assert measured["share"] == pytest.approx(0.07, abs=0.003)
    assert measured["room"]["share"] == pytest.approx(0.01, abs=0.001)
    line = ambient_line(measured)
    assert line.startswith(
        "Ambient share of the light, from the unlit side: 0.070 (median of p 0.050"
    )
    assert line.endswith("the room alone, from the ambient-only images: 0.010.")


def test_a_light_experiment_aligns_its_test_images_on_the_input_photo(tmp_path, synthetic):
    """Camera and pose are held under every lamp: a test image takes its input photo's
    landmarks (not its own: its face is 12 px to the side here), a pose experiment's test
    image its own, and an image of another size than its input photo is refused."""
    from faceset.validate.experiment import INPUT_LANDMARKS, ambient_share, real_faces

    photo = synthetic_photo(
        synthetic, np.random.default_rng(3), size=160, noise=0.0, pose=Pose(yaw=0.0)
    ).image
    write_image(tmp_path / "input.png", photo)
    write_image(tmp_path / "shifted.png", np.roll(photo, 12, axis=1))
    write_image(tmp_path / "smaller.png", photo[:150])
    frontal = RealImage(tmp_path / "input.png", "p")
    shifted = RealImage(tmp_path / "shifted.png", "p", light_azimuth=50.0)
    light, _ = real_faces({"p": (frontal, [shifted])}, "light", quiet=True, embed=False)
    pose, _ = real_faces({"p": (frontal, [shifted])}, "pose", quiet=True, embed=False)
    assert light[shifted.path].found_by == INPUT_LANDMARKS
    np.testing.assert_array_equal(light[shifted.path].landmarks, light[frontal.path].landmarks)
    assert pose[shifted.path].found_by != INPUT_LANDMARKS
    moved = pose[shifted.path].landmarks - pose[frontal.path].landmarks
    assert np.median(moved[:, 0]) == pytest.approx(12, abs=2)  # its own face, found
    smaller = RealImage(tmp_path / "smaller.png", "p", light_azimuth=50.0)
    faces, skipped = real_faces({"p": (frontal, [smaller])}, "light", quiet=True, embed=False)
    assert smaller.path not in faces and frontal.path in faces  # left out, the run goes on
    assert skipped == [
        "smaller.png: 160x150, not its input photo input.png's 160x160 (a light experiment "
        "holds camera and pose)"
    ]
    dark = RealImage(tmp_path / "smaller.png", "p", ambient_only=True)  # read there too
    notes = []
    measured = ambient_share({"p": (frontal, [shifted])}, [dark], light, notes)
    assert measured is None and notes[0].startswith("smaller.png: 160x150")


def test_landmarks_say_how_the_face_was_found():
    from faceset.validate.faces import find_landmarks

    blank = np.full((120, 100, 3), 128, np.uint8)  # no detector finds a face here
    marks, found_by = find_landmarks(blank, None)
    assert found_by == "full image" and marks.shape == (68, 2)
    assert find_landmarks(blank, (10, 20, 60, 70))[1] == "labelled"


def test_the_light_options_reach_both_synthetic_sets():
    from faceset.validate.experiment import synthetic_specs

    base = {
        "size": 64,
        "lights": {"shadows": True, "ambient_share": 0.01, "specular": "fitted"},
        "poses": {"relative": True},
    }
    specs = synthetic_specs("light", [(0.0, 0.0), (30.0, 10.0)], base)
    for spec in specs.values():
        assert spec.data["poses"]["relative"] is True  # the input photo's pose
        assert spec.data["lights"]["shadows"] is True
        assert spec.data["lights"]["ambient_share"] == 0.01
        assert spec.data["lights"]["specular"] == "fitted"
    matte = synthetic_specs("pose", [(0.0, 0.0), (30.0, 0.0)], {"size": 64})
    assert all(spec.data["lights"]["specular"] == 0 for spec in matte.values())
    views = specs["uncontrolled"].views()
    assert all(0 <= v.light_azimuth <= 30 and 0 <= v.light_elevation <= 10 for v in views)


def test_the_experiment_adds_only_what_the_protocol_fixes_and_labelled_variants():
    """The headline: the user's partial spec, plus a light experiment's pose (the input
    photo's); nothing else over the defaults of faceset make. The variants (the input's
    labelled lamp, the database's ambient share) reach the fit and the views only when given."""
    from faceset.validate.experiment import experiment_rendering

    assert experiment_rendering("pose", {"size": 64}) == {"size": 64}
    assert experiment_rendering("light", {"size": 64}) == {"size": 64, "poses": {"relative": True}}
    light = experiment_rendering("light", {"size": 64}, {"share": 0.07}, (0, 0))
    assert light["lights"] == {"ambient_share": 0.07}
    # the input photos' light is known: the fit keeps their lamp and the same ambient share
    assert light["fit"]["light_direction"] == [0.0, 0.0]
    assert light["fit"]["ambient_share"] == 0.07 and light["fit"]["optimizer"] == "de+lm"
    options = DatasetSpec.parse(light).fit_options()[0]  # a valid spec
    assert options.light_direction == (0.0, 0.0) and options.ambient_share == 0.07
    given = {
        "background": {"type": "colour"},
        "lights": {"ambient_share": 0.2},
        "fit": {"optimizer": "lm", "light_direction": [10, 0]},
    }
    own = experiment_rendering("light", given, {"share": 0.07}, (0, 0))
    assert own["background"] == {"type": "colour"} and own["lights"]["ambient_share"] == 0.2
    assert own["fit"] == {"optimizer": "lm", "light_direction": [10, 0], "ambient_share": 0.2}
    # the user's own lamp share without the variant: the views' alone, the fit's own split
    assert "fit" not in experiment_rendering("light", {"lights": {"ambient_share": 0.2}})


def test_spec_changes_name_every_value_off_the_defaults_and_why():
    from faceset.validate.experiment import draw_spec, spec_changes

    given = {"size": 96, "fits": 2, "lights": {"specular": "fitted"}}
    spec = DatasetSpec.parse({**draw_spec(given, 1), "poses": {"relative": True}}).data
    changes = {key: (value, why) for key, value, why in spec_changes(spec, given)}
    assert changes["size"] == (96, "--spec") and changes["fits"] == (2, "--spec")
    assert changes["lights.specular"] == ("fitted", "--spec")
    assert changes["seed"] == (1, "the draw: the view seed")
    assert changes["fit.seed"][0] == 2  # draw 1 of fits 2: seeds 2, 3
    assert changes["poses.relative"][1].startswith("the protocol")
    assert set(changes) == {"size", "fits", "lights.specular", "seed", "fit.seed", "poses.relative"}


def test_halves_split_the_identities_alternately():
    from faceset.validate.experiment import halves

    assert halves(["p5", "p1", "p3", "p2", "p4"]) == {"A": ["p1", "p3", "p5"], "B": ["p2", "p4"]}
    assert halves(["a", "b", "c"]) == {}  # a half of one identity recognises nothing


def test_a_light_experiment_refuses_relative_lights_before_any_work(tmp_path, synthetic):
    from faceset.errors import ParameterError
    from faceset.validate.experiment import run_validation

    for name in ("a.png", "b.png"):
        (tmp_path / name).write_bytes(b"x")  # never read: the spec is refused first
    (tmp_path / "labels.csv").write_text(
        "path,subject,light_azimuth_deg,light_elevation_deg\na.png,s1,0,0\nb.png,s1,-50,10\n"
    )
    spec = {"lights": {"relative": True, "azimuth": [0, 30]}, "poses": {"yaw": 10}}
    with pytest.raises(ParameterError, match="lights.relative is for pose experiments"):
        run_validation(
            tmp_path, tmp_path / "labels.csv", tmp_path / "out", synthetic, spec, quiet=True
        )
    assert not (tmp_path / "out").exists()


def test_identity_preservation_counts_synthetic_and_real_views_by_hand():
    """Embeddings placed by hand along one axis: the synthetic views and the real test photos
    within 0.6 of their input photo, per light bin, and the matched ratio."""
    from faceset.validate.experiment import SyntheticFace, identity_preservation
    from faceset.validate.faces import Face

    def face(x: float) -> Face:
        e = np.zeros(128, np.float32)
        e[0] = x
        return Face(grey=np.zeros(4, np.float32), embedding=e, landmarks=np.zeros((68, 2)))

    def image(name, identity, azimuth):
        return RealImage(Path(name), identity, light_azimuth=azimuth)

    a0, a30, a70 = image("a0", "a", 0), image("a30", "a", 30), image("a70", "a", 70)
    b0, b30 = image("b0", "b", 0), image("b30", "b", 30)
    real = {
        Path("a0"): face(0.0),
        Path("a30"): face(0.5),
        Path("a70"): face(0.8),
        Path("b0"): face(10.0),
        Path("b30"): face(10.3),
    }
    splits = {"a": (a0, [a30, a70]), "b": (b0, [b30])}
    synthetic = [
        SyntheticFace("a", "controlled", (30.0, 0.0), face(0.7)),  # 0.7: out
        SyntheticFace("a", "jitter", (31.0, 0.0), face(0.2)),  # 0.2: in
        SyntheticFace("a", "controlled", (70.0, 0.0), face(0.4)),  # 0.4: in
        SyntheticFace("b", "controlled", (30.0, 0.0), face(10.1)),
    ]  # 0.1: in
    got = identity_preservation("light", splits, real, synthetic)
    within, real_within = got["within_same_person"], got["real_within_same_person"]
    assert within["overall"][:2] == [3, 4]
    assert within["20-40"][:2] == [2, 3] and within["60-80"][:2] == [1, 1]
    assert real_within["overall"][:2] == [2, 3]  # a30 (0.5) and b30 (0.3); a70 (0.8) is not
    assert real_within["20-40"][:2] == [2, 2] and real_within["60-80"][:2] == [0, 1]
    ratio = got["matched_ratio"]
    # a30: |0.7 - 0.5| / 0.5; b30: |10.1 - 10.3| / 0.3; a70: |0.4 - 0.8| / 0.8
    assert ratio["20-40"][0] == pytest.approx((0.2 / 0.5 + 0.2 / 0.3) / 2, rel=1e-5)
    assert ratio["60-80"][0] == pytest.approx(0.5, rel=1e-5)
    assert ratio["overall"][1] == 3


def test_the_randomized_principal_axes_span_the_exact_ones():
    from faceset.validate.recognition import principal_axes

    rng = np.random.default_rng(5)
    scales = np.r_[np.linspace(10, 3, 20), np.full(180, 0.1)]  # 20 strong directions
    basis = np.linalg.qr(rng.standard_normal((300, 200)))[0]
    gallery = (rng.standard_normal((150, 200)) * scales) @ basis.T + 4.0
    mean, axes = principal_axes(gallery, 20)  # randomized: 30 of 150
    exact = np.linalg.svd(gallery - gallery.mean(0), full_matrices=False)[2][:20]
    assert np.allclose(mean, gallery.mean(0))
    # the same subspace: the projection of each exact axis onto it keeps its length
    assert np.allclose(np.linalg.norm(exact @ axes.T, axis=1), 1.0, atol=1e-6)
    assert np.allclose(np.abs(np.sum(axes[:5] * exact[:5], axis=1)), 1.0, atol=1e-6)


def test_a_pose_experiment_makes_what_make_views_makes_by_default(tmp_path):
    """The default is the protocol: validate's controlled set of a pose experiment is the spec
    `faceset make --views` gives a CSV of the test poses (plus the jitter clusters)."""
    from faceset.dataset.views import read_views_csv
    from faceset.validate.experiment import JITTER, synthetic_specs

    conditions = [(-15.0, 0.0), (0.0, 15.0), (30.0, -15.0)]
    (tmp_path / "views.csv").write_text(
        "yaw,pitch\n" + "".join(f"{y},{p}\n" for y, p in conditions)
    )
    made = DatasetSpec.parse({"jitter": {"count": JITTER, "degrees": 3.0}})
    made = made.with_views(read_views_csv(tmp_path / "views.csv"))
    controlled = synthetic_specs("pose", conditions, {})["controlled"]
    assert {k: v for k, v in controlled.data.items() if k != "views"} == {
        k: v for k, v in made.data.items() if k != "views"
    }
    assert controlled.views() == made.views()
