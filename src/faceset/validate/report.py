"""The validation report: ``results.json``, ``report.md`` and the plots (accuracy against pose
or light per training set, Fig 5.18; accuracy per subject and training set, Fig 6.10; identity
preservation and the matched distance ratio per bin)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..atomic import write_text
from ..figures import pyplot, save_figure
from .experiment import TRAINING_SETS
from .labels import bin_order
from .recognition import rate

LABELS = {
    "frontal": "(a) frontal only",
    "uncontrolled": "(b) + uncontrolled synthetic",
    "controlled": "(c) + controlled synthetic",
    "real": "(d) real (leave-one-out)",
}
PARTS = {"all": "all identities", "A": "half A", "B": "half B"}


def _percent(value: float, undefined: str) -> str:
    return undefined if np.isnan(value) else f"{100 * value:.1f}%"  # a target is a threshold


def _mean_spread(entry: list[float], undefined: str = "-") -> str:
    """``mean ± spread`` of a summary entry ([mean, spread, n]) as percentages."""
    mean, spread, _ = entry
    if np.isnan(mean):
        return undefined
    return f"{100 * mean:.1f} ± {100 * spread:.1f}%"


def _bins(table: dict) -> list[str]:
    return sorted((k for k in table["frontal"] if k != "overall"), key=bin_order)


def plot_results(results: dict, out: Path) -> list[str]:
    """accuracy_<rec>.png: the mean over the draws per bin and training set, the spread as
    error bars (all identities); subjects_<rec>.png: the mean per identity; identity.png."""
    plt = pyplot()
    factor = results["factor"]
    axis = "|yaw| (degrees)" if factor == "pose" else "|light azimuth| (degrees)"
    written = []
    summary = results["summary"]["parts"]["all"]
    draws = results["draws"]
    for rec, table in summary.items():
        bins = sorted((k for k in table["frontal"] if k != "overall"), key=bin_order)
        fig, ax = plt.subplots(figsize=(6.5, 4))
        for s in TRAINING_SETS:
            ax.errorbar(
                bins,
                [100 * table[s][b][0] for b in bins],
                yerr=[100 * table[s][b][1] for b in bins],
                marker="o",
                capsize=3,
                label=LABELS[s],
            )
        ax.set(
            xlabel=axis,
            ylabel="recognition rate (%)",
            ylim=(0, 102),
            title=f"{rec}: accuracy against {factor}, mean of {len(draws)} draws (Fig 5.18)",
        )
        ax.legend(fontsize=8)
        save_figure(fig, out / f"accuracy_{rec}.png")
        ids = results["identities"]
        per = [d["parts"]["all"]["per_identity"][rec] for d in draws]
        fig, ax = plt.subplots(figsize=(max(6.5, 0.8 * len(ids)), 4))
        width = 0.8 / len(TRAINING_SETS)
        for i, s in enumerate(TRAINING_SETS):
            ax.bar(
                np.arange(len(ids)) + i * width,
                [100 * np.mean([rate(p[s][k]) for p in per]) for k in ids],
                width,
                label=LABELS[s],
            )
        ax.set_xticks(np.arange(len(ids)) + 0.4 - width / 2, ids, rotation=30, fontsize=8)
        ax.set(
            ylabel="recognition rate (%)",
            ylim=(0, 102),
            title=f"{rec}: per subject and training set, mean of {len(draws)} draws (Fig 6.10)",
        )
        ax.legend(fontsize=7, ncol=2, loc="upper center", bbox_to_anchor=(0.5, -0.22))  # below:
        # inside the axes it hid the first subjects' bars
        save_figure(fig, out / f"subjects_{rec}.png")
        written += [f"accuracy_{rec}.png", f"subjects_{rec}.png"]
    ident = draws[0].get("identity")
    if ident is None:  # a run without dlib's recogniser
        return written
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 3.8))
    within = ident["within_same_person"]
    real_within = ident.get("real_within_same_person", {})  # absent from older results.json
    bins = sorted((k for k in within if k != "overall"), key=bin_order)
    x = np.arange(len(bins))
    left.bar(
        x - 0.2,
        [100 * within[b][2] for b in bins],
        0.4,
        color="tab:green",
        label="synthetic (controlled)",
    )
    left.bar(
        x + 0.2,
        [100 * real_within[b][2] if b in real_within else 0 for b in bins],
        0.4,
        color="tab:gray",
        label="real test photos",
    )
    left.set_xticks(x, bins)
    left.legend(fontsize=7, loc="lower left")
    left.set(
        xlabel=axis,
        ylabel="% within 0.6 of the input",
        ylim=(0, 102),
        title="identity preservation",
    )
    ratio = ident["matched_ratio"]
    bins = sorted((k for k in ratio if k != "overall"), key=bin_order)
    right.bar(bins, [ratio[b][0] for b in bins], color="tab:purple")
    right.axhline(1.0, color="k", lw=0.8)
    right.axhline(0.95, color="tab:red", lw=0.8, ls="--")
    right.set(
        xlabel=axis,
        ylabel="d(synthetic, real) / d(input, real)",
        title=f"{factor}-matched distance ratio",
    )
    for ax in (left, right):
        ax.tick_params(axis="x", labelsize=8)  # eight light bins' labels ran into each other
    save_figure(fig, out / "identity.png")
    return [*written, "identity.png"]


def ambient_line(ambient: dict) -> str:
    """The report's line on the measured ambient share (experiment.ambient_share)."""
    shares = ", ".join(f"{k} {v:.3f}" for k, v in ambient["per_identity"].items())
    method = ambient.get("method", "ambient-only images")
    line = f"Ambient share of the light, from the {method}: {ambient['share']:.3f}"
    line += f" (median of {shares})"
    room = ambient.get("room")
    if room and room["method"] != method:
        line += f"; the room alone, from the ambient-only images: {room['share']:.3f}"
    return line + "."


def _identity_lines(ident: dict, factor: str) -> list[str]:
    """The report's identity preservation table (experiment.identity_preservation)."""
    within, ratio = ident["within_same_person"], ident["matched_ratio"]
    real_within = ident.get("real_within_same_person", {})
    lines = [
        "## Identity preservation (dlib)",
        "",
        "| bin | synthetic within 0.6 of the input "
        f"| real test photos within 0.6 of the input | {factor}-matched ratio |",
        "|---|---|---|---|",
    ]

    def share(counts: dict, b: str) -> str:
        return f"{100 * counts[b][2]:.1f}% ({counts[b][0]}/{counts[b][1]})" if b in counts else "-"

    for b in sorted(set(within) | set(ratio), key=lambda k: -1 if k == "overall" else bin_order(k)):
        r = f"{ratio[b][0]:.3f} (n={ratio[b][1]})" if b in ratio else "-"
        lines.append(f"| {b} | {share(within, b)} | {share(real_within, b)} | {r} |")
    return [*lines, "", "![identity](identity.png)", ""]


def _recognition_lines(results: dict) -> list[str]:
    """Per part (all identities, each half) and recogniser: the mean ± spread over the draws
    of every training set's rate and the gap closed, per bin."""
    lines = []
    n = len(results["draws"])
    for part, recs in results["summary"]["parts"].items():
        for rec, table in recs.items():
            bins = [
                "overall",
                *sorted((k for k in table["frontal"] if k != "overall"), key=bin_order),
            ]
            ids = results["identities"] if part == "all" else results["halves"][part]
            lines += [
                f"## Recognition: {rec}, {PARTS[part]} ({', '.join(ids)}), "
                f"mean ± spread of {n} draws",
                "",
                "| training set | "
                + " | ".join(f"{b} (n={table['probes'][b]})" for b in bins)
                + " |",
                "|---" * (len(bins) + 1) + "|",
            ]
            for s in TRAINING_SETS:
                lines.append(
                    f"| {LABELS[s]} | " + " | ".join(_mean_spread(table[s][b]) for b in bins) + " |"
                )
            lines.append(
                "| gap closed (c-a)/(d-a) | "
                + " | ".join(_mean_spread(table["gap_closed"][b], "no gap (d <= a)") for b in bins)
                + " |"
            )
            lines.append("")
            if part == "all":
                lines += [f"![accuracy](accuracy_{rec}.png) ![subjects](subjects_{rec}.png)", ""]
    return lines


def _pose_estimator_lines(results: dict) -> list[str]:
    pose = results["summary"].get("pose_estimator")
    if pose is None:
        return []
    n = len(results["draws"])
    samples = results["draws"][0]["pose_estimator"]["samples"]
    lines = [
        f"## Downstream: a head-pose estimator (HOG + ridge on yaw), mean ± spread of {n} draws",
        "",
        "Trained on the real photos (R, {R} images), the controlled synthetic images (S, {S}) or "
        "both (S+R) of the other identities; tested on each identity's real photos (leave one "
        "identity out). Target: MAE(S) <= 1.1 MAE(R).".format(**samples),
        "",
        "| training set | yaw MAE (degrees) |",
        "|---|---|",
    ]
    for k in ("R", "S", "S+R"):
        lines.append(f"| {k} | {pose[k][0]:.2f} ± {pose[k][1]:.2f} |")
    lines += [f"| MAE(S) / MAE(R) | {pose['S/R'][0]:.3f} ± {pose['S/R'][1]:.3f} |", ""]
    bias = results["summary"].get("pose_estimator_bias")
    if bias:
        yaws = list(bias["R"])
        lines += [
            "Mean signed error (predicted - labelled yaw, degrees) by the test photos' "
            "labelled yaw: a set whose turned faces differ from the photos' reads them as "
            "less turned (negative at positive yaws, positive at negative ones). The last row, "
            "R on S, is the other direction: the estimator of the real photos reading the "
            "synthetic images (by their labelled yaw). Opposite signs to S's: the synthetic "
            "faces turn more than the photos at the same label; the same signs: they differ "
            "from the photos in appearance, and each estimator falls back toward the mean yaw.",
            "",
            "| training set | " + " | ".join(yaws) + " |",
            "|---|" + "---|" * len(yaws),
        ]
        for k in bias:
            cells = [
                f"{bias[k][y][0]:+.1f} ± {bias[k][y][1]:.1f}" if y in bias[k] else "-" for y in yaws
            ]
            lines.append(f"| {k} | " + " | ".join(cells) + " |")
        lines.append("")
    return lines


def write_report(results: dict, out: Path) -> Path:
    """results.json, the plots and report.md in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "results.json", json.dumps(results, indent=1))
    plots = plot_results(results, out)
    factor = results["factor"]
    draws = results["draws"]
    title = f"# faceset validate: {len(results['identities'])} identities, factor: {factor}"
    lines = [title, ""]
    if results.get("variants"):
        lines += [
            "**A variant, not the headline**: it reads more than the input photos and the "
            "labelled conditions:",
            "",
        ]
        lines += [f"- `{k}`: {v}" for k, v in results["variants"].items()] + [""]
    lines += [
        f"{len(draws)} draws (each its own fits and views): "
        + "; ".join(
            f"{d['folder']}: view seed {d['seed']}, fit seeds {d['fit_seeds']}" for d in draws
        ),
        "",
        "The synthetic images' spec: the defaults of `faceset make` except (key: value, why):",
        "",
    ]
    lines += [f"- `{key}`: `{json.dumps(value)}` ({why})" for key, value, why in results["changes"]]
    lines.append("")
    found_by = results.get("real_faces_found_by")
    if found_by:
        counts = ", ".join(f"{method} {n}" for method, n in found_by.items())
        lines += [
            f"How the real images' landmarks were found (dlib's predictor in the labelled "
            f"box, a detector's or the whole image; a light experiment's test images take "
            f"their input photo's): {counts}",
            "",
        ]
    if results.get("skipped"):
        lines += ["Real images left out: " + "; ".join(results["skipped"]), ""]
    if results.get("ambient"):
        lines += [ambient_line(results["ambient"]), ""]
    if results.get("software"):
        lines += ["Software: " + ", ".join(f"{k} {v}" for k, v in results["software"].items()), ""]
    lines += _recognition_lines(results)
    lines += _pose_estimator_lines(results)
    if draws[0].get("identity") is not None:
        within = results["summary"]["identity_within"]
        lines += [
            "Identity preservation, synthetic within 0.6 of the input, mean ± spread: "
            + ", ".join(f"{k} {_mean_spread(v)}" for k, v in within.items()),
            "",
            f"Draw 0 ({draws[0]['folder']}) in full:",
            "",
        ]
        lines += _identity_lines(draws[0]["identity"], factor)
    else:
        lines += [
            "## Identity preservation (dlib)",
            "",
            "Not measured: this run used only "
            + ", ".join(results["summary"]["parts"]["all"])
            + ".",
            "",
        ]
    lines += ["## Fidelity at the input view (each draw's first fit)", ""]
    lines += ["| draw | identity | PSNR (dB) | SSIM | identity distance |", "|---|---|---|---|---|"]
    for d in draws:
        for identity, f in d["fidelity"].items():
            if f:
                lines.append(
                    f"| {d['folder']} | {identity} | {f['psnr']:.2f} | {f['ssim']:.3f} | "
                    f"{f['identity_distance']:.3f} |"
                )
    lines += ["", "Plots: " + ", ".join(plots)]
    write_text(out / "report.md", "\n".join(lines) + "\n")
    return out / "report.md"
