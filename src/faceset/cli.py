"""The ``faceset`` command: parses arguments, calls the library, reports. Nothing else."""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

from . import __version__
from .errors import FacesetError, ParameterError


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def _light_direction(text: str) -> tuple[float, float]:
    try:
        azimuth, elevation = (float(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected AZIMUTH,ELEVATION in degrees, got {text!r}"
        ) from None
    return azimuth, elevation


def _workers(text: str) -> int | None:
    return None if text == "auto" else _positive_int(text)


def _model_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--model",
        metavar="NAME|PATH",
        help="morphable model: a name (ict, synthetic) or a .npz/.mat/.h5/FaceXModel path "
        "(default: $FACESET_MODEL or ict)",
    )


def _cmd_models_list(args) -> int:
    from .model.store import list_models

    rows = list_models()
    width = max(len(r["name"]) for r in rows)
    for r in rows:
        print(f"{r['name']:<{width}}  {r['status']:<13}  {r['location']}")
        print(f"{'':<{width}}  {r['description']}")
    return 0


def _cmd_models_info(args) -> int:
    from .model.store import describe, load_model, locate

    location = locate(args.name)
    info = describe(load_model(args.name, progress=not args.quiet))
    info["location"] = str(location.path) if location.path else "built-in"
    info["source"] = location.source
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    print(f"model       {info['name']}  ({info['source']}: {info['location']})")
    print(
        f"mesh        {info['vertices']:,} vertices, {info['triangles']:,} triangles, "
        f"extent {' x '.join(map(str, info['extent_cm']))} cm"
    )
    print(f"shape       {info['shape_modes']} modes (coefficients ~ N(0, 1))")
    colour = (
        f"{info['colour_modes']} modes" if info["has_colour_model"] else "none (from the photo)"
    )
    print(f"colour      {colour}")
    names = ", ".join(info["expression_names"][:8])
    more = ", ..." if info["expressions"] > 8 else ""
    print(f"expressions {info['expressions']}" + (f" ({names}{more})" if names else ""))
    print(f"uv          {'yes' if info['has_uv'] else 'no'}")
    print(f"landmarks   {info['landmarks'] or 'none'}")
    regions = ", ".join(f"{k} ({v:,})" for k, v in info["regions"].items())
    print(f"regions     {regions or 'none'}")
    return 0


def _cmd_models_install(args) -> int:
    from .model.store import install

    path = install(args.name, source=args.source, progress=not args.quiet)
    print(f"installed {args.name} to {path}")
    return 0


def _cmd_sample(args) -> int:
    from .model.store import load_model
    from .samples import parse_modes, render_samples

    modes = parse_modes(args.modes) if args.modes else None
    model = load_model(args.model, progress=not args.quiet)
    rows = render_samples(
        model,
        args.output,
        args.count,
        size=args.size,
        seed=args.seed,
        modes=modes,
        progress=not args.quiet,
    )
    print(f"wrote {len(rows)} renders of model {model.name} to {args.output}")
    return 0


def _cmd_fit(args) -> int:
    from . import reconstruct as rc
    from .fitting import plausibility
    from .fitting.pipeline import FitOptions
    from .image.detect import parse_face_box
    from .image.landmarks import read_marked_landmarks
    from .model.store import load_model
    from .progress import PhotoProgress

    options = FitOptions(
        detector=args.detector,
        landmarker=args.landmarker,
        face_index=args.face,
        face_box=parse_face_box(args.face_box) if args.face_box else None,
        diffusion=args.diffusion,
        optimizer=args.optimizer,
        projection=args.projection,
        focal=args.focal,
        shape_modes=args.modes,
        population=args.population,
        generations=args.generations,
        time_budget=args.time_budget,
        silhouette=args.silhouette,
        light_direction=args.light_direction,
        ambient_share=args.ambient_share,
        seed=args.seed,
    )
    landmarks, markup = read_marked_landmarks(args.landmarks) if args.landmarks else (None, "file")
    photo = rc.read_photo(args.photo)
    model = load_model(args.model, progress=not args.quiet)
    with PhotoProgress(args.quiet) as progress:
        progress.step("fitting")
        observation = rc.observe_with(photo, options, landmarks, markup)
        result = rc.fit(observation, model, options, progress=progress.fit_step)
        if args.texture != "none":
            progress.step("texture")
            result = rc.texture(result, size=args.texture_size, method=args.texture)
        progress.step("writing")
        result.save(args.output)
    plausibility.warn(photo, result.fit, str(args.photo))
    name = args.photo.name
    notes = (rc.glasses_note(result, name), rc.not_modelled_note(result, name))
    for message in [*result.messages, *(n for n in notes if n)]:
        print(f"faceset: note: {message}", file=sys.stderr)
    p = result.pose
    print(
        f"fitted {args.photo} with {model.name}: yaw {p.yaw:+.1f}, pitch {p.pitch:+.1f}, "
        f"roll {p.roll:+.1f} degrees, landmark NME {result.nme:.3f}, "
        f"{result.seconds:.2f} s -> {args.output}"
    )
    return 0


def _make_spec(args):
    from .dataset.spec import DatasetSpec
    from .dataset.views import read_views_csv

    spec = DatasetSpec.load(args.spec) if args.spec else DatasetSpec.parse()
    overrides = {
        k: v
        for k, v in (
            ("size", args.size),
            ("format", args.format),
            ("seed", args.seed),
            ("model", args.model),
        )
        if v is not None
    }
    if args.face is not None:  # the fit's choice of face: part of the fit's key (a refit)
        overrides["fit"] = {**spec.data["fit"], "face_index": args.face}
    if overrides:
        spec = DatasetSpec.parse({**spec.data, **overrides})
    if args.views:
        spec = spec.with_views(read_views_csv(args.views))
    return spec


def _cmd_make(args) -> int:
    from . import make
    from .fitting import plausibility

    with plausibility.allowed(args.allow_implausible):
        report = make(
            args.input,
            args.output,
            spec=_make_spec(args),
            identity=args.identity,
            engine=args.engine,
            workers=args.workers,
            address=args.address,
            quiet=args.quiet,
            fit_dir=args.fit,
        )
    for line in report.skipped:
        print(f"faceset: skipped {line}", file=sys.stderr)
    if report.rendered:
        rate = report.rendered / max(report.render_seconds, 1e-9)
        speed = (
            f"{report.rendered} rendered now in {report.render_seconds:.1f} s, {rate:.3g} images/s"
        )
    else:
        speed = "every image was already there"
    print(
        f"made {report.images} images of {len(report.identities)} identit"
        f"{'y' if len(report.identities) == 1 else 'ies'} in {args.output} "
        f"({speed}; {report.seconds:.1f} s in all); how to load them: "
        f"{args.output / 'README.md'}"
    )
    return 0 if not report.skipped else 3


def _cmd_validate(args) -> int:
    from . import validate

    recognisers = None
    if args.recognisers is not None:
        recognisers = tuple(args.recognisers.split(","))
    results = validate(
        args.real,
        args.labels,
        args.output,
        spec=args.spec,
        model=args.model,
        max_yaw=args.max_yaw,
        recognisers=recognisers,
        quiet=args.quiet,
        draws=args.draws,
        first_draw=args.first_draw,
        variants=tuple(v for v in (args.variant or "").split(",") if v),
    )
    report = results["report"]
    unfound = results["real_faces_found_by"].get("full image", 0)
    if unfound:
        print(
            f"faceset: no detector found a face in {unfound} real image(s): their landmarks "
            f"were predicted in the whole image (see the report)",
            file=sys.stderr,
        )
    n = len(results["draws"])
    for rec, table in results["summary"]["parts"]["all"].items():
        a, c, d, gap = (
            table[s]["overall"] for s in ("frontal", "controlled", "real", "gap_closed")
        )
        print(
            f"{rec}, mean ± spread of {n} draws: frontal {100 * a[0]:.1f}%, + controlled "
            f"synthetic {100 * c[0]:.1f} ± {100 * c[1]:.1f}%, real {100 * d[0]:.1f}% (gap closed "
            f"{100 * gap[0]:.1f} ± {100 * gap[1]:.1f}%)"
        )
    print(f"report: {report}")
    return 0


def _cmd_serve(args) -> int:
    try:
        import uvicorn

        from .web.app import create_app
    except ImportError:
        raise FacesetError(
            "faceset serve needs the web extra: pip install 'faceset[web]'"
        ) from None
    from .model.store import load_model

    if args.host not in ("127.0.0.1", "localhost", "::1"):
        print(
            f"faceset: note: serving on {args.host}: reachable from other machines", file=sys.stderr
        )
    app = create_app(args.data, load_model(args.model, progress=not args.quiet), host=args.host)
    print(f"faceset: open http://{args.host}:{args.port}/ (data in {args.data})")
    uvicorn.run(app, host=args.host, port=args.port, log_level="warning")
    return 0


DEMO_SPEC = {
    "size": 192,
    "poses": {"yaw": {"min": -30, "max": 30, "step": 15}, "pitch": 0},
    "lights": {"azimuth": [-45, 0, 45], "elevation": 0},
    "expressions": ["neutral", "smile", "open_mouth"],
}


def _cmd_demo(args) -> int:
    from .dataset.make import make_dataset
    from .dataset.spec import DatasetSpec
    from .errors import ModelNotFoundError
    from .image.io import write_image
    from .model.store import DEFAULT_MODEL, install, load_model, locate

    spec = args.model
    try:
        import skimage.data
    except ImportError:
        raise FacesetError(
            "the demo photo comes from scikit-image: pip install 'faceset[demo]'"
        ) from None

    try:
        locate(spec)
    except ModelNotFoundError:
        if spec not in (None, DEFAULT_MODEL):
            raise
        print(f"model {DEFAULT_MODEL} is not installed; installing it first")
        install(DEFAULT_MODEL, progress=not args.quiet)
    model = load_model(spec, progress=not args.quiet)
    out = Path(args.output)
    photo = write_image(out / "input" / "astronaut.png", skimage.data.astronaut())
    dataset = DatasetSpec.parse({**DEMO_SPEC, "seed": args.seed})
    report = make_dataset(photo, out / "dataset", dataset, model, quiet=args.quiet)
    print(
        f"demo: {report.images} images of the astronaut (skimage.data.astronaut) in "
        f"{out / 'dataset'}; look at {out / 'dataset' / 'contact_sheet.html'} "
        f"(or contact_sheet.png), the fit in {out / 'dataset' / 'fits' / 'astronaut'}"
    )
    return 0


OUTPUT_DIR = "the output folder (made if missing)"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="faceset",
        description="One face photo in, a large labelled face dataset out.",
    )
    parser.add_argument("--version", action="version", version=f"faceset {__version__}")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    models = sub.add_parser("models", help="list, describe and install morphable models")
    models_sub = models.add_subparsers(dest="models_command", required=True, metavar="ACTION")
    p = models_sub.add_parser("list", help="known and installed models")
    p.set_defaults(func=_cmd_models_list)
    p = models_sub.add_parser("info", help="describe a model")
    p.add_argument(
        "name",
        nargs="?",
        default=None,
        metavar="NAME|PATH",
        help="a model name or file (default: --model's choice: $FACESET_MODEL, else ict)",
    )
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=_cmd_models_info)
    p = models_sub.add_parser("install", help="download (or take from a file) and convert a model")
    p.add_argument("name", choices=["ict"], help="the model to install")
    p.add_argument(
        "--from",
        dest="source",
        metavar="PATH|URL",
        help="a FaceXModel folder, a repository archive or a URL",
    )
    p.set_defaults(func=_cmd_models_install)

    p = sub.add_parser("sample", help="render random faces of the model (Fig 5.7b, Fig 3.5)")
    p.add_argument("-o", "--output", required=True, type=Path, metavar="DIR", help=OUTPUT_DIR)
    p.add_argument("--count", type=_positive_int, default=8, metavar="N", help="random faces")
    p.add_argument("--size", type=_positive_int, default=256, metavar="PIXELS", help="image side")
    p.add_argument("--seed", type=int, default=0, help="random seed of the faces and views")
    p.add_argument(
        "--modes",
        metavar="K|K1,K2,...",
        help="shape modes; a list renders one face with each count",
    )
    _model_option(p)
    p.set_defaults(func=_cmd_sample)

    p = sub.add_parser("fit", help="fit the morphable model to one photo")
    p.add_argument("photo", type=Path, metavar="PHOTO", help="the photo (JPEG, PNG, ...)")
    p.add_argument("-o", "--output", required=True, type=Path, metavar="DIR", help=OUTPUT_DIR)
    p.add_argument(
        "--detector",
        default="hog",
        metavar="NAME",
        help="the face detector tried first: hog (dlib's HOG), viola-jones (OpenCV's "
        "cascades), cnn (dlib's CNN: slower, finds turned faces) or a registered plug-in; the "
        "others are tried after it (default: %(default)s)",
    )
    p.add_argument(
        "--face",
        type=int,
        default=None,
        metavar="INDEX",
        help="which face when there are several (0 = largest)",
    )
    p.add_argument("--face-box", metavar="x,y,w,h|full", help="skip detection: this box")
    p.add_argument(
        "--landmarks",
        type=Path,
        metavar="FILE",
        help="68 landmarks (.json, .csv, .pts) instead of dlib's",
    )
    p.add_argument(
        "--landmarker",
        default="dlib",
        metavar="NAME",
        help="who marks the 68 points: dlib (dlib's shape predictor); facemesh (MediaPipe's "
        "468-point face mesh model bundled with faceset, run by LiteRT; needs pip install "
        "'faceset[facemesh]'); mediapipe (MediaPipe's attention face mesh; needs pip install "
        "--no-deps mediapipe==0.10.14 absl-py flatbuffers protobuf attrs); or a registered "
        "plug-in (default: %(default)s)",
    )
    p.add_argument(
        "--diffusion",
        type=int,
        default=20,
        metavar="N",
        help="anisotropic diffusion iterations (0: off)",
    )
    p.add_argument(
        "--optimizer",
        choices=["lm", "de", "de+lm"],
        default="de+lm",
        help="lm: the fast path (closed forms and Levenberg-Marquardt, about 0.1 s); de: "
        "Differential Evolution in every stage; de+lm: DE then LM polishing (about 4 s)",
    )
    p.add_argument(
        "--projection",
        choices=["weak_perspective", "perspective", "orthographic"],
        default="weak_perspective",
        help="the camera model of the fit (docs/design.md)",
    )
    p.add_argument(
        "--focal",
        type=float,
        default=None,
        metavar="PIXELS",
        help="focal length (default: the image diagonal)",
    )
    p.add_argument("--modes", type=int, default=70, metavar="K", help="shape modes to fit")
    p.add_argument("--population", type=int, default=50, metavar="NP", help="DE population size")
    p.add_argument(
        "--generations", type=int, default=40, metavar="G", help="DE generations per stage"
    )
    p.add_argument(
        "--time-budget",
        type=float,
        default=None,
        metavar="SECONDS",
        help="a total time budget for the DE stages, split over them (default: none)",
    )
    p.add_argument(
        "--silhouette",
        action="store_true",
        help="fit the outline below the eyes (cheeks, jaw, sides of the neck) to "
        "the photo's head region (GrabCut) after the landmarks; off by "
        "default: see docs/texture.md",
    )
    p.add_argument(
        "--light-direction",
        type=_light_direction,
        default=None,
        metavar="AZ,EL",
        help="the photo's lamp where it is known (degrees, the labels' convention: "
        "azimuth positive on the subject's right, elevation up); the fit keeps "
        "it",
    )
    p.add_argument(
        "--ambient-share",
        type=float,
        default=None,
        metavar="S",
        help="the share of the photo's light that is ambient, where it is known "
        "(0: one flash in a dark room); the fit keeps it",
    )
    p.add_argument(
        "--texture",
        choices=["projection", "mls", "none"],
        default="projection",
        help="how the photo is mapped onto the face (chapter 6)",
    )
    p.add_argument(
        "--texture-size",
        type=_positive_int,
        default=512,
        metavar="PIXELS",
        help="side of each UV tile of the texture atlas",
    )
    p.add_argument("--seed", type=int, default=0, help="random seed of the DE searches")
    _model_option(p)
    p.set_defaults(func=_cmd_fit)

    p = sub.add_parser("make", help="one photo or a folder of photos to a labelled dataset")
    p.add_argument("input", type=Path, metavar="INPUT", help="a photo, or a folder of photos")
    p.add_argument(
        "-o", "--output", required=True, type=Path, metavar="OUT", help="the dataset folder"
    )
    p.add_argument("--spec", type=Path, metavar="FILE", help="a YAML or JSON dataset spec")
    p.add_argument(
        "--views",
        type=Path,
        metavar="FILE.csv",
        help="controlled views (yaw, pitch, roll, light_azimuth, light_elevation, "
        "...): replace the spec's views",
    )
    p.add_argument("--identity", metavar="NAME", help="the person's name (a single photo)")
    p.add_argument(
        "--face",
        type=int,
        default=None,
        metavar="INDEX",
        help="which face when a photo has several (0 = largest; overrides the spec's "
        "fit.face_index)",
    )
    p.add_argument(
        "--fit",
        type=Path,
        metavar="DIR",
        help="the folder faceset fit wrote for this photo (same photo and model): its fit is "
        "textured and baked instead of fitting the photo again",
    )
    p.add_argument(
        "--size",
        type=_positive_int,
        default=None,
        metavar="PIXELS",
        help="image side (overrides the spec's size; default 128)",
    )
    p.add_argument(
        "--format",
        choices=["png", "jpg"],
        default=None,
        help="image format (overrides the spec's; default png)",
    )
    p.add_argument(
        "--seed", type=int, default=None, help="random seed (overrides the spec's; default 0)"
    )
    p.add_argument(
        "--engine",
        choices=["local", "ray"],
        default="local",
        help="local: this machine's processes; ray: a Ray cluster (pip install 'faceset[cluster]')",
    )
    p.add_argument(
        "--workers",
        type=_workers,
        default=None,
        metavar="N|auto",
        help="worker processes (local; 1: this process) or CPUs of a local Ray; "
        "auto (default): every CPU for runs of 512 images or more",
    )
    p.add_argument(
        "--allow-implausible",
        action="store_true",
        help="make the dataset of a fit that does not look like a face (a warning instead "
        "of a refusal)",
    )
    p.add_argument("--address", metavar="ADDR", help="a running Ray cluster (--engine ray)")
    _model_option(p)
    p.set_defaults(func=_cmd_make)

    p = sub.add_parser("validate", help="the recognition experiment on labelled real photos")
    p.add_argument("--real", required=True, type=Path, metavar="DIR", help="the photos")
    p.add_argument(
        "--labels",
        required=True,
        type=Path,
        metavar="CSV",
        help="path, identity and pose (yaw, pitch) or light columns",
    )
    p.add_argument(
        "-o", "--output", required=True, type=Path, metavar="OUT", help="the report folder"
    )
    p.add_argument(
        "--spec",
        type=Path,
        metavar="FILE",
        help="dataset spec for the synthetic images (size, fit, ...; the views are the protocol's)",
    )
    p.add_argument(
        "--max-yaw", type=float, default=45.0, metavar="DEGREES", help="test poses up to this |yaw|"
    )
    p.add_argument(
        "--recognisers",
        metavar="LIST",
        help="eigenfaces and/or embedding (dlib's, with the identity checks), "
        "comma-separated; default both (eigenfaces alone: several times faster)",
    )
    p.add_argument(
        "--draws",
        type=int,
        default=3,
        metavar="N",
        help="independent draws (fit and view seeds) every figure is the mean and spread of "
        "(default 3)",
    )
    p.add_argument(
        "--first-draw",
        type=int,
        default=0,
        metavar="K",
        help="the first draw's index (runs of other draws in parallel; bench/validate.py --join)",
    )
    p.add_argument(
        "--variant",
        metavar="LIST",
        help="labelled variants that read more than the input photos and the labelled "
        "conditions: input-light (the fit is told the inputs' labelled lamp), "
        "database-ambient (the ambient share measured on the database's images)",
    )
    _model_option(p)
    p.set_defaults(func=_cmd_validate)

    p = sub.add_parser("serve", help="the web page: landmarks, fit, live preview, datasets")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default: this machine)")
    p.add_argument("--port", type=_positive_int, default=8000, help="TCP port to listen on")
    p.add_argument(
        "--data",
        type=Path,
        default=Path("faceset-data"),
        metavar="DIR",
        help="where uploads, fits and datasets are kept",
    )
    _model_option(p)
    p.set_defaults(func=_cmd_serve)

    p = sub.add_parser(
        "demo", help="the main job on the demo photo: a small dataset and its contact sheet"
    )
    p.add_argument(
        "-o",
        "--output",
        type=Path,
        default=Path("faceset-demo"),
        metavar="DIR",
        help="where the fit and the dataset go",
    )
    p.add_argument("--seed", type=int, default=0, help="random seed of the dataset")
    _model_option(p)
    p.set_defaults(func=_cmd_demo)
    _every_parser_shows_defaults(parser)
    return parser


class _HelpWithDefaults(argparse.HelpFormatter):
    """Help text followed by "(default: X)" where an option has a default worth printing and
    its help does not give it already."""

    def _get_help_string(self, action):
        text = action.help or ""
        default = action.default
        shown = "%(default)" in text or "default" in text.lower()
        if shown or default in (None, False, argparse.SUPPRESS) or not action.option_strings:
            return text
        return f"{text} (default: %(default)s)"


def _every_parser_shows_defaults(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = _HelpWithDefaults
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in action.choices.values():
                _every_parser_shows_defaults(child)


def _print_note(message, category, filename, lineno, file=None, line=None) -> None:
    """Warnings meant for the user (a photo downscaled on reading, an implausible fit) as
    one ``faceset: note:`` line each; others as Python prints them."""
    from .errors import FacesetWarning

    if issubclass(category, FacesetWarning):
        print(f"faceset: {category.label}: {message}", file=sys.stderr)
    else:
        sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    warnings.showwarning = _print_note
    try:
        return args.func(args)
    except (FacesetError, ParameterError) as exc:
        print(f"faceset: error: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:
        where = f" ({exc.filename})" if getattr(exc, "filename", None) else ""
        print(f"faceset: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("faceset: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
