#!/usr/bin/python3
"""Figures from `srbf bench methods --csv` files and `--images` folders, redrawn without
re-rendering.

Usage: /usr/bin/python3 tools/plot_study.py OUT_DIR RUNS.csv [RUNS.csv ...]
       /usr/bin/python3 tools/plot_study.py OUT_DIR --images IMAGES_DIR [--crop X,Y,W,H|auto]
       /usr/bin/python3 tools/plot_study.py OUT_DIR --report STUDY.json [STUDY.json ...]

Per scene in the CSV files, OUT_DIR/<scene>.png (and .pdf) holds:
  - relMSE against spp (log-log; the mean over seeds, the band their min..max),
  - relMSE against GPU time (log-log; the same runs),
  - equal-time efficiency (1 / (relMSE x GPU ms)) relative to the best baseline method (the
    mis variants), one bar per method.
relMSE is the column with the reference's own noise subtracted.

With --images, OUT_DIR/<IMAGES_DIR's name>_images.png (and .pdf) shows the reference and each
method's image (the bench's first seed, at equal time), each with its relMSE map below it
(log scale, 1e-4 black to 1 white); --crop marks a region of the image (pixels, from the top
left; auto: the centre, a quarter of each side) and adds it enlarged as an inset, the same
region for every method.

With --report, OUT_DIR/index.html ties a study together: per `bench methods --json` file, the
machine, the reference and its noise, every table (relMSE and efficiency against the best
baseline, at each spp level and at equal time) and the figures of that scene found in OUT_DIR
(<scene>.png, <scene>_images.png); it links only files that exist.

Needs matplotlib from Debian (apt-get install python3-matplotlib).
"""
import collections
import csv
import html
import json
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.patches  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402

BASELINES = ("mis", "mis-balance", "mis+comp")


def is_baseline(method):
    return method.split("@")[0] in BASELINES


def load(paths):
    scenes = collections.OrderedDict()
    for path in paths:
        with open(path, newline="") as f:
            for row in csv.DictReader(f):
                scenes.setdefault(row["scene"], []).append(row)
    return scenes


def mean(values):
    return sum(values) / len(values)


def plot_scene(scene, rows, out_dir):
    methods = list(collections.OrderedDict.fromkeys(r["method"] for r in rows))
    by = collections.defaultdict(list)
    for r in rows:
        by[(r["method"], r["mode"], float(r["spp"]) if r["mode"] == "spp" else 0.0)].append(r)
    fig, (a_spp, a_time, a_eff) = plt.subplots(1, 3, figsize=(16, 5))
    colours = plt.get_cmap("tab20").colors  # one colour per method (tab10 repeats after 10)
    for k, m in enumerate(methods):
        levels = sorted(s for (mm, mode, s) in by if mm == m and mode == "spp")
        if not levels:
            continue
        err = [[float(r["relmse_minus_ref_noise"]) for r in by[(m, "spp", s)]] for s in levels]
        ms = [mean([float(r["gpu_ms"]) for r in by[(m, "spp", s)]]) for s in levels]
        mid = [mean(e) for e in err]
        style = "--" if is_baseline(m) else "-"
        line, = a_spp.loglog(levels, mid, style, marker="o", label=m, color=colours[(2 * k) % 20 + (k // 10) % 2])
        a_spp.fill_between(levels, [min(e) for e in err], [max(e) for e in err], color=line.get_color(), alpha=0.15)
        a_time.loglog(ms, mid, style, marker="o", color=line.get_color(), label=m)
    a_spp.set_xlabel("samples per pixel")
    a_spp.set_ylabel("relMSE (reference noise subtracted)")
    a_time.set_xlabel("GPU ms")
    a_time.set_ylabel("relMSE")
    for a in (a_spp, a_time):
        a.grid(True, which="both", alpha=0.3)
    a_spp.legend(fontsize=7)

    # Equal time: efficiency of each method relative to the best baseline.
    eff = {}
    for m in methods:
        runs = by.get((m, "time", 0.0))
        if runs:
            eff[m] = 1.0 / (mean([float(r["relmse_minus_ref_noise"]) for r in runs]) *
                            mean([float(r["gpu_ms"]) for r in runs]))
    base = max((e for m, e in eff.items() if is_baseline(m)), default=None)
    if base:
        names = [m for m in methods if m in eff]
        a_eff.barh(names, [eff[m] / base for m in names],
                   color=["grey" if is_baseline(m) else "tab:blue" for m in names])
        a_eff.axvline(1.0, color="k", lw=0.8)
        a_eff.set_xscale("log")
        a_eff.set_xlabel("equal-time efficiency / best baseline")
        a_eff.invert_yaxis()
    else:
        a_eff.set_axis_off()
    r0 = rows[0]
    fig.suptitle(f"{scene} ({r0['width']}x{r0['height']})")
    fig.tight_layout()
    stem = os.path.join(out_dir, os.path.splitext(os.path.basename(scene))[0])
    for ext in ("png", "pdf"):
        fig.savefig(f"{stem}.{ext}", dpi=120)
    plt.close(fig)
    return stem + ".png"


def plot_images(images_dir, crop, out_dir):
    names = sorted(f[:-4] for f in os.listdir(images_dir) if f.endswith(".png") and not f.endswith("_error.png"))
    names = ["reference"] + [n for n in names if n != "reference"]
    fig, axes = plt.subplots(2, len(names), figsize=(3 * len(names), 6.4), squeeze=False)
    for k, name in enumerate(names):
        image = plt.imread(os.path.join(images_dir, name + ".png"))
        top = axes[0][k]
        top.imshow(image)
        top.set_title(name, fontsize=9)
        if crop == "auto":  # the centre, a quarter of each side
            crop = [image.shape[1] * 3 // 8, image.shape[0] * 3 // 8, max(1, image.shape[1] // 4), max(1, image.shape[0] // 4)]
        if crop:
            x, y, w, h = crop
            top.add_patch(matplotlib.patches.Rectangle((x - 0.5, y - 0.5), w, h, fill=False, color="yellow", lw=1))
            inset = top.inset_axes([0.6, 0.0, 0.4, 0.4])
            inset.imshow(image[y:y + h, x:x + w], interpolation="nearest")
            inset.set_xticks([])
            inset.set_yticks([])
            for spine in inset.spines.values():
                spine.set_color("yellow")
        error = os.path.join(images_dir, name + "_error.png")
        if os.path.exists(error):
            axes[1][k].imshow(plt.imread(error), interpolation="nearest")
            axes[1][k].set_title("relMSE per pixel, 1e-4 to 1 (log)", fontsize=7)
        else:
            axes[1][k].set_axis_off()
        for a in (top, axes[1][k]):
            a.set_xticks([])
            a.set_yticks([])
    fig.tight_layout()
    stem = os.path.join(out_dir, os.path.basename(os.path.normpath(images_dir)) + "_images")
    for ext in ("png", "pdf"):
        fig.savefig(f"{stem}.{ext}", dpi=120)
    plt.close(fig)
    return stem + ".png"


def fmt(value, digits=3):
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:.{digits}g}" if math.isfinite(value) else str(value)
    return html.escape(str(value))


def write_report(out_dir, paths):
    parts = ["<!DOCTYPE html><html><head><meta charset='utf-8'><title>srbf study</title>",
             "<style>body{font-family:sans-serif;max-width:1400px}table{border-collapse:collapse;margin:8px 0}"
             "td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}th{background:#eee}</style></head><body>",
             "<h1>srbf: speed against error</h1>",
             "<p>relMSE has the reference's own noise subtracted; efficiency is 1 / (relMSE x GPU ms); both are "
             "relative to the best baseline of each table (mis variants). Direct lighting from environment maps "
             "only.</p>"]
    for path in paths:
        with open(path) as f:
            study = json.load(f)
        scene = os.path.splitext(os.path.basename(study["scene"]))[0]
        machine = study["machine"]
        ref = study["reference"]
        parts.append(f"<h2>{html.escape(scene)}</h2>")
        parts.append(f"<p>{study['width']}x{study['height']}, {study['seeds']} seeds; {html.escape(machine['cpu'])} "
                     f"({machine['hardware_threads']} threads), {html.escape(machine['device'])}; reference "
                     f"{fmt(ref.get('spp'))} spp mis in two halves, its relMSE {fmt(ref['noise_relmse'])}.</p>")
        for table in study["tables"]:
            title = f"{table['spp']} spp" if table["mode"] == "spp" else f"equal time ({fmt(table['gpu_ms_budget'])} GPU ms)"
            parts.append(f"<h3>{title}, against {html.escape(table['baseline'])}</h3><table><tr><th>method</th><th>spp</th>"
                         "<th>GPU ms</th><th>relMSE</th><th>relMSE / baseline</th><th>efficiency / baseline</th>"
                         "<th>deep shadow / baseline</th></tr>")
            for row in table["rows"]:
                parts.append("<tr>" + "".join(f"<td>{fmt(row.get(k))}</td>" for k in (
                    "method", "spp", "gpu_ms", "relmse", "relmse_over_baseline", "efficiency",
                    "shadow_relmse_over_baseline")) + "</tr>")
            parts.append("</table>")
        for figure in (f"{scene}.png", f"{scene}_images.png"):
            if os.path.exists(os.path.join(out_dir, figure)):
                parts.append(f"<p><img src='{html.escape(figure)}' style='max-width:100%'></p>")
    parts.append("</body></html>")
    out = os.path.join(out_dir, "index.html")
    with open(out, "w") as f:
        f.write("\n".join(parts))
    return out


def main(argv):
    if len(argv) < 3:
        sys.stderr.write(__doc__)
        return 2
    out_dir, paths = argv[1], argv[2:]
    if paths[0] == "--report":
        if len(paths) < 2:
            sys.stderr.write(__doc__)
            return 2
        os.makedirs(out_dir, exist_ok=True)
        print("wrote", write_report(out_dir, paths[1:]))
        return 0
    if paths[0] == "--images":
        if len(paths) not in (2, 4) or (len(paths) == 4 and paths[2] != "--crop"):
            sys.stderr.write(__doc__)
            return 2
        crop = None
        if len(paths) == 4:
            try:
                crop = "auto" if paths[3] == "auto" else [int(v) for v in paths[3].split(",")]
            except ValueError:
                crop = []
        if crop not in (None, "auto") and (len(crop) != 4 or min(crop) < 0 or crop[2] == 0 or crop[3] == 0):
            sys.stderr.write("plot_study: --crop takes X,Y,W,H (pixels, W and H positive) or auto\n")
            return 2
        os.makedirs(out_dir, exist_ok=True)
        print("wrote", plot_images(paths[1], crop, out_dir))
        return 0
    os.makedirs(out_dir, exist_ok=True)
    for scene, rows in load(paths).items():
        bad = [r for r in rows if not math.isfinite(float(r["relmse_minus_ref_noise"]))]
        if bad:
            sys.stderr.write(f"plot_study: {scene}: {len(bad)} runs with a non-finite relMSE skipped\n")
            rows = [r for r in rows if r not in bad]
        print("wrote", plot_scene(scene, rows, out_dir))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
