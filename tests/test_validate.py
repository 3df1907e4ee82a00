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
from faceset.validate.labels import RealImage, condition_bin, read_labels, split
from faceset.validate.recognition import accuracy_by_bin, eigenfaces, leave_one_out, nearest
from faceset.validate.report import ambient_line, gap_closed, write_report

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


def test_the_experiment_end_to_end(tmp_path, synthetic_set, synthetic):
    from faceset.validate.experiment import JITTER, run_validation

    # the spec's view-making keys are the protocol's (ignored); its light options stay
    spec = {
        "size": 64,
        "fit": {"optimizer": "lm", "shape_modes": 10, "texture_size": 128},
        "poses": {"yaw": [60]},
        "lights": {"azimuth": [30], "shadows": True},
    }
    results = run_validation(
        synthetic_set, synthetic_set / "labels.csv", tmp_path / "out", synthetic, spec, quiet=True
    )
    assert results["factor"] == "pose" and results["identities"] == ["ann", "bea"]
    assert results["spec"]["lights"] == {"relative": True, "shadows": True}
    assert "framing" not in results["spec"]  # the photos show the whole head: not tight crops
    # every real image's face: by its labelled box, a detector or (none found) the whole image
    assert sum(results["real_faces_found_by"].values()) == 2 * 4
    made = yaml.safe_load((tmp_path / "out/synthetic/controlled/spec.yaml").read_text())
    assert made["lights"]["shadows"] is True and made["lights"]["relative"] is True
    for rec in ("eigenfaces", "embedding"):
        table = results["recognition"][rec]
        for training in ("frontal", "uncontrolled", "controlled", "real"):
            assert table[training]["overall"][1] == 6  # 2 identities x 3 test images
            assert "0-15" not in table[training]
            assert table[training]["15-30"][1] == 4 and table[training]["30-45"][1] == 2
        per = results["per_identity"][rec]["real"]
        assert per["ann"][1] == per["bea"][1] == 3
    # the controlled set: the 3 test poses, each a cluster of 1 + JITTER, per identity
    within = results["identity"]["within_same_person"]
    assert within["overall"][1] == 2 * 3 * (1 + JITTER)
    assert results["identity"]["matched_ratio"]["overall"][1] == 6
    manifest = tmp_path / "out/synthetic/controlled/images/metadata.csv"
    with open(manifest) as fh:
        yaws = {float(r["yaw"]) for r in csv.DictReader(fh) if r["identity"] == "ann"}
    assert {-20.0, 20.0, 40.0} <= yaws
    # no test photo was used as an input
    inputs = sorted(p.name for p in (tmp_path / "out/inputs").iterdir())
    assert inputs == ["ann.png", "ann.pts", "bea.png", "bea.pts"]
    report = write_report(results, tmp_path / "out")
    text = report.read_text()
    assert "gap closed" in text and "(d) real (leave-one-out)" in text
    assert "How the real images' landmarks were found" in text
    assert "real test photos within 0.6 of the input" in text
    # what produced the figures: the package versions
    software = results["software"]
    assert software["numpy"] == np.__version__ and software["faceset"] == faceset.__version__
    assert f"numpy {np.__version__}" in text
    assert results["identity"]["real_within_same_person"]["overall"][1] == 6
    for plot in ("accuracy_eigenfaces.png", "subjects_embedding.png", "identity.png"):
        assert (tmp_path / "out" / plot).stat().st_size > 1000
    assert json.loads((tmp_path / "out/results.json").read_text())["factor"] == "pose"


def test_a_light_experiment_end_to_end(tmp_path, synthetic):
    """Two synthetic identities under a frontal lamp (the input), lamps at -50, 50 and 100
    degrees (the tests) and one with the lamp off: the test images take the input photo's
    landmarks, the ambient share comes from the side-lit one, the fit is told the input's
    lamp, and the synthetic images are lit from the tests' directions."""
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
    spec = {
        "size": 64,
        "fits": 1,
        "fit": {"optimizer": "lm", "shape_modes": 10, "texture_size": 128},
    }
    results = run_validation(
        tmp_path,
        tmp_path / "labels.csv",
        tmp_path / "out",
        synthetic,
        spec,
        quiet=True,
        recognisers=("eigenfaces",),
    )
    assert results["factor"] == "light"
    assert results["real_faces_found_by"] == {INPUT_LANDMARKS: 6, "labelled": 2}
    table = results["recognition"]["eigenfaces"]
    for training in ("frontal", "uncontrolled", "controlled", "real"):
        assert table[training]["overall"][1] == 6  # 2 identities x 3 lamps
        assert table[training]["40-60"][1] == 4 and table[training]["80-100"][1] == 2
    assert results["ambient"]["method"] == "unlit side"  # from the lamp at 100 degrees
    # the unlit cheek keeps the ambient 0.4, over the frontal lamp's 0.4 + 0.6 cos: 0.4-0.7
    assert 0.4 <= results["ambient"]["share"] < 0.7
    made = results["spec"]
    assert made["fit"]["light_direction"] == [0.0, 0.0]  # the inputs' lamp, told the fit
    assert made["lights"]["shadows"] is True and made["poses"] == {"relative": True}
    rows = pq.read_table(tmp_path / "out/synthetic/controlled/manifest.parquet").to_pylist()
    lit = {round(r["light_azimuth"]) for r in rows if r["kind"] == "controlled"}  # base views
    assert lit == {-50, 50, 100}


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
    )
    assert list(results["recognition"]) == ["eigenfaces"] and "identity" not in results
    table = results["recognition"]["eigenfaces"]
    assert table["controlled"]["overall"][1] == 6 and table["real"]["30-45"][1] == 2
    text = write_report(results, tmp_path / "out").read_text()
    assert "## Recognition: eigenfaces" in text and "## Recognition: embedding" not in text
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
    light = real_faces({"p": (frontal, [shifted])}, "light", quiet=True, embed=False)
    pose = real_faces({"p": (frontal, [shifted])}, "pose", quiet=True, embed=False)
    assert light[shifted.path].found_by == INPUT_LANDMARKS
    np.testing.assert_array_equal(light[shifted.path].landmarks, light[frontal.path].landmarks)
    assert pose[shifted.path].found_by != INPUT_LANDMARKS
    moved = pose[shifted.path].landmarks - pose[frontal.path].landmarks
    assert np.median(moved[:, 0]) == pytest.approx(12, abs=2)  # its own face, found
    smaller = RealImage(tmp_path / "smaller.png", "p", light_azimuth=50.0)
    with pytest.raises(FacesetError, match="holds camera and pose.*160x150.*input.png 160x160"):
        real_faces({"p": (frontal, [smaller])}, "light", quiet=True, embed=False)
    dark = RealImage(tmp_path / "smaller.png", "p", ambient_only=True)  # read there too
    with pytest.raises(FacesetError, match="holds camera and pose.*160x150"):
        ambient_share({"p": (frontal, [shifted])}, [dark], light)


def test_landmarks_say_how_the_face_was_found():
    from faceset.validate.faces import find_landmarks

    blank = np.full((120, 100, 3), 128, np.uint8)  # no detector finds a face here
    marks, found_by = find_landmarks(blank, None)
    assert found_by == "full image" and marks.shape == (68, 2)
    assert find_landmarks(blank, (10, 20, 60, 70))[1] == "labelled"


def test_tight_crops_are_told_from_photos_that_show_the_head(tmp_path):
    """A photo cropped to the face (the default frame, twice the landmarks' box, reaches
    past it) is a tight crop; the same face in a wider photo is not; most inputs decide."""
    from faceset.validate.experiment import tight_crops
    from faceset.validate.faces import Face

    marks = np.array([[30, 30], [90, 30], [90, 100], [30, 100]] * 17, float)  # a 60 x 70 box
    real, images = {}, {}
    for name, shape, shift in (("tight", (120, 110), 0), ("wide", (300, 300), 90)):
        write_image(tmp_path / f"{name}.png", np.zeros((*shape, 3), np.uint8))
        images[name] = RealImage(tmp_path / f"{name}.png", name)
        real[images[name].path] = Face(np.zeros(1), np.zeros(128), marks + shift)
    tight, wide = images["tight"], images["wide"]
    assert tight_crops([tight], real) and not tight_crops([wide], real)
    assert tight_crops([tight, tight, wide], real) and not tight_crops([tight, wide], real)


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


def test_each_experiment_renders_what_its_real_images_hold_fixed():
    from faceset.validate.experiment import experiment_rendering

    light = experiment_rendering("light", {"size": 64}, {"share": 0.07}, (0, 0))
    assert light["poses"] == {"relative": True}  # the camera and pose stay, the lamp moves
    assert light["background"] == {"type": "original", "relit": True}
    assert light["lights"] == {"shadows": True, "ambient_share": 0.07}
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
    unlabelled = experiment_rendering("light", {}, None, None)  # inputs under different lamps
    assert "light_direction" not in unlabelled["fit"] and "ambient_share" not in unlabelled["fit"]
    pose = experiment_rendering("pose", {"lights": {"shadows": True}})
    assert pose["lights"] == {"relative": True, "shadows": True}
    # the photo meshed on the head: its hair, ears and neck turn with it
    assert pose["background"] == {"type": "original"} and "poses" not in pose
    assert "fit" not in pose  # the photo's light is not labelled in a pose experiment
    # the synthetic views wear the input's glasses, as the real test images do, unless told
    assert pose["glasses"] == light["glasses"] == "worn"
    assert experiment_rendering("pose", {"glasses": "removed"})["glasses"] == "removed"
    # ... and draw from several fits of the input photo
    assert pose["fits"] == light["fits"] == 3
    assert experiment_rendering("light", {"fits": 1})["fits"] == 1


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
