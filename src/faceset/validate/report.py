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


def gap_closed(table: dict, key: str) -> float:
    """(c - a) / (d - a) for one bin: the share of the gap to real training that the
    controlled synthetic images close."""
    a, c, d = (rate(table[s][key]) for s in ("frontal", "controlled", "real"))
    return (c - a) / (d - a) if d - a > 1e-9 else float("nan")


def _percent(value: float, undefined: str) -> str:
    return undefined if np.isnan(value) else f"{100 * value:.1f}%"  # a target is a threshold


def _bins(table: dict) -> list[str]:
    return sorted((k for k in table["frontal"] if k != "overall"), key=bin_order)


def plot_results(results: dict, out: Path) -> list[str]:
    plt = pyplot()
    factor = results["factor"]
    axis = "|yaw| (degrees)" if factor == "pose" else "|light azimuth| (degrees)"
    written = []
    for rec, table in results["recognition"].items():
        bins = _bins(table)
        fig, ax = plt.subplots(figsize=(6.5, 4))
        for s in TRAINING_SETS:
            ax.plot(bins, [100 * rate(table[s][b]) for b in bins], marker="o", label=LABELS[s])
        ax.set(
            xlabel=axis,
            ylabel="recognition rate (%)",
            ylim=(0, 102),
            title=f"{rec}: accuracy against {factor} (Fig 5.18)",
        )
        ax.legend(fontsize=8)
        save_figure(fig, out / f"accuracy_{rec}.png")
        per = results["per_identity"][rec]
        ids = results["identities"]
        fig, ax = plt.subplots(figsize=(max(6.5, 0.8 * len(ids)), 4))
        width = 0.8 / len(TRAINING_SETS)
        for i, s in enumerate(TRAINING_SETS):
            ax.bar(
                np.arange(len(ids)) + i * width,
                [100 * rate(per[s][k]) for k in ids],
                width,
                label=LABELS[s],
            )
        ax.set_xticks(np.arange(len(ids)) + 0.4 - width / 2, ids, rotation=30, fontsize=8)
        ax.set(
            ylabel="recognition rate (%)",
            ylim=(0, 102),
            title=f"{rec}: per subject and training set (Fig 6.10)",
        )
        ax.legend(fontsize=7, ncol=2, loc="upper center", bbox_to_anchor=(0.5, -0.22))  # below:
        # inside the axes it hid the first subjects' bars
        save_figure(fig, out / f"subjects_{rec}.png")
        written += [f"accuracy_{rec}.png", f"subjects_{rec}.png"]
    ident = results.get("identity")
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


def write_report(results: dict, out: Path) -> Path:
    """results.json, the plots and report.md in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "results.json", json.dumps(results, indent=1))
    plots = plot_results(results, out)
    factor = results["factor"]
    lines = [
        f"# faceset validate: {len(results['identities'])} identities, factor: {factor}",
        "",
        f"Spec of the synthetic images: `{json.dumps(results['spec'])}`",
        "",
    ]
    found_by = results.get("real_faces_found_by")
    if found_by:
        counts = ", ".join(f"{method} {n}" for method, n in found_by.items())
        lines += [
            f"How the real images' landmarks were found (dlib's predictor in the labelled "
            f"box, a detector's or the whole image; a light experiment's test images take "
            f"their input photo's): {counts}",
            "",
        ]
    if results.get("ambient"):
        lines += [ambient_line(results["ambient"]), ""]
    if results.get("software"):  # absent from older results.json
        lines += ["Software: " + ", ".join(f"{k} {v}" for k, v in results["software"].items()), ""]
    for rec, table in results["recognition"].items():
        bins = ["overall", *_bins(table)]
        lines += [
            f"## Recognition: {rec}",
            "",
            "| training set | " + " | ".join(bins) + " |",
            "|---" * (len(bins) + 1) + "|",
        ]
        for s in TRAINING_SETS:
            cells = [
                f"{100 * rate(table[s][b]):.1f}% ({table[s][b][0]}/{table[s][b][1]})" for b in bins
            ]
            lines.append(f"| {LABELS[s]} | " + " | ".join(cells) + " |")
        lines.append(
            "| gap closed (c-a)/(d-a) | "
            + " | ".join(_percent(gap_closed(table, b), "no gap (d <= a)") for b in bins)
            + " |"
        )
        lines += ["", f"![accuracy](accuracy_{rec}.png) ![subjects](subjects_{rec}.png)", ""]
    if results.get("identity") is not None:
        lines += _identity_lines(results["identity"], factor)
    else:
        lines += [
            "## Identity preservation (dlib)",
            "",
            "Not measured: this run used only " + ", ".join(results["recognition"]) + ".",
            "",
        ]
    lines += ["## Fidelity at the input view", ""]
    lines += ["| identity | PSNR (dB) | SSIM | identity distance |", "|---|---|---|---|"]
    for identity, f in results["fidelity"].items():
        if f:
            lines.append(
                f"| {identity} | {f['psnr']:.2f} | {f['ssim']:.3f} | {f['identity_distance']:.3f} |"
            )
    lines += ["", "Plots: " + ", ".join(plots)]
    write_text(out / "report.md", "\n".join(lines) + "\n")
    return out / "report.md"
