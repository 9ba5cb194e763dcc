"""Realism of a (simulated) dataset seen through the radar baseline: OS-CFAR vs the paper's OS-CFAR column.

For the frames of a split that keep their raw ADC: OS-CFAR points (the paper's baseline, default
reference parameters unless given) are scored against the BEV target as ground truth
(``grid.image_to_points(bev, 0.5)``), per scene, next to the paper's Table I OS-CFAR figures for
the matching ColoRadar scene. Two descriptive figures quantify what the paper describes:

* sparsity: OS-CFAR points per frame against the BEV target's occupied pixels and the LiDAR
  points (BEV-filtered, as stored) per frame;
* angular smearing: the half-power (-3 dB) azimuth width of the strongest return in each RAH
  range row that holds a return at least 15 dB above the frame's median (degrees), against the
  array's Rayleigh resolution at boresight, and the width of the LiDAR structures in the BEV.

And one of learnability: the ROC AUC of the RAH's pixel values as a predictor of the BEV target
(all frames of the split), 0.5 meaning no information.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from pathlib import Path

import numpy as np

from ..data.dataset import LEGACY_ARRAY_ORIENTATION, DatasetSplit
from ..metrics import frame_metrics, summarize
from ..radar.adc import samples_to_cube
from ..radar.cfar import OSCFARDetector, OSCFARParams
from ..radar.frontend import rah_builder_for_dataset
from ..radar.rah import RAHBuilder
from .evaluate import PAPER_TABLE_I, CFARMethod, evaluate, paper_column, select_frames
from .report import write_report


def _summary_dict(summary) -> dict:
    return {"chamfer_m": summary.chamfer_m, "hausdorff_m": summary.hausdorff_m, "f_score": summary.f_score}


class RealismError(ValueError):
    pass


def radar_builder(split: DatasetSplit) -> RAHBuilder:
    meta = split.meta
    if not meta.waveform:
        raise RealismError(f"{split.root}: dataset.json has no waveform (no ADC was stored)")
    return rah_builder_for_dataset(meta)


def half_power_widths_deg(power: np.ndarray, column_deg: float, min_contrast_db: float = 15.0) -> list[float]:
    """-3 dB azimuth widths (deg) of the strongest return of each strong range row."""
    floor = float(np.median(power))
    widths = []
    for row in power:
        peak = int(np.argmax(row))
        if floor <= 0 or row[peak] < floor * 10 ** (min_contrast_db / 10):
            continue
        half = row[peak] / 2
        lo = peak
        while lo > 0 and row[lo - 1] >= half:
            lo -= 1
        hi = peak
        while hi < row.size - 1 and row[hi + 1] >= half:
            hi += 1
        widths.append((hi - lo + 1) * column_deg)
    return widths


def structure_widths_deg(bev: np.ndarray, column_deg: float) -> list[float]:
    """Azimuth widths (deg) of the runs of occupied BEV pixels along each range row."""
    widths = []
    for row in np.asarray(bev) > 0.5:
        if not row.any():
            continue
        padded = np.concatenate([[False], row, [False]])
        starts = np.flatnonzero(~padded[:-1] & padded[1:])
        ends = np.flatnonzero(padded[:-1] & ~padded[1:])
        widths += list((ends - starts) * column_deg)
    return widths


class _NoExtrinsicTruth:
    """BEV ground truth as the paper's released code built it: LiDAR points taken as radar-frame points.

    Only for simulated datasets, whose LiDAR scans are regenerated from the provenance (scene,
    seeds and parameters recorded in dataset.json). The builder keeps the identity extrinsic.
    """

    def __init__(self, split: DatasetSplit):
        from ..data.bev import BEVBuilder, BEVParams

        provenance = split.meta.provenance
        self.available = provenance.get("source") == "simulator" and "simulation" in provenance
        self.split = split
        self.plan = provenance.get("plan", {})
        self.specs = provenance.get("simulation", {})
        bev_params = BEVParams.from_dict(split.meta.bev_params)
        self.builder = BEVBuilder(split.meta.grid, None, bev_params)
        self._sim = {}

    def _simulator(self, name: str):
        from ..sim.lidar import LidarSimParams
        from ..sim.radar import RadarSimParams
        from ..sim.scenes import make_scene
        from ..sim.sequence import SequenceParams, SequenceSimulator

        if name not in self._sim:
            spec = self.specs[name]
            self._sim = {
                name: SequenceSimulator(
                    make_scene(spec["kind"], spec["scene_seed"]),
                    spec["seed"],
                    radar_params=RadarSimParams(
                        **{
                            "array_orientation": self.plan.get("array_orientation", LEGACY_ARRAY_ORIENTATION),
                            **self.plan.get("radar_params", {}),
                        }
                    ),
                    lidar_params=LidarSimParams(**self.plan.get("lidar_params", {})),
                    params=SequenceParams(
                        **{"num_frames": self.plan["frames_per_sequence"], **self.plan.get("sequence_params", {})}
                    ),
                )
            }
        return self._sim[name]

    def points(self, index: int) -> np.ndarray:
        sequence = self.split.meta.sequences[int(self.split.sequence[index])]
        sim = self._simulator(sequence.id)
        frame = int(self.split.frame[index])
        scan = int(np.argmin(np.abs(sim.lidar_times_s - sim.radar_times_s[frame])))
        bev, _ = self.builder(sim.lidar_scan(scan).points)
        return self.split.meta.grid.target_points(bev)


def pixel_auc(scores: np.ndarray, labels: np.ndarray) -> float:
    """ROC AUC of per-pixel scores for binary labels (Mann-Whitney U, ties averaged)."""
    from scipy.stats import rankdata

    scores = np.asarray(scores, dtype=np.float64).ravel()
    labels = np.asarray(labels).ravel() > 0.5
    positives = int(labels.sum())
    negatives = labels.size - positives
    if positives == 0 or negatives == 0:
        return math.nan
    ranks = rankdata(scores)
    return float((ranks[labels].sum() - positives * (positives + 1) / 2) / (positives * negatives))


def realism_report(
    root: str | Path,
    out_dir: str | Path,
    split_name: str = "test",
    max_frames_per_scene: int | None = None,
    cfar_params: OSCFARParams | None = None,
    progress: bool = True,
) -> dict:
    split = DatasetSplit(root, split_name)
    builder = radar_builder(split)
    detector = OSCFARDetector(builder, cfar_params or OSCFARParams())
    method = CFARMethod(detector)
    frames = select_frames(split, [method], max_frames_per_scene)
    if not frames:
        raise RealismError(f"{root}/{split_name}: no frame keeps its ADC (simulate with --store-adc test or all)")
    result = evaluate(split, [method], frames, progress=progress)
    grid = split.meta.grid
    column_deg = math.degrees(grid.azimuth_resolution_rad)
    antenna = builder.config.antenna
    aperture = float(np.ptp(antenna.virtual_positions[:, 0]) + 1) * builder.spatial_scale  # in half wavelengths
    rayleigh_deg = math.degrees(2.0 / aperture)

    scenes = {}
    examples = []
    wrong_truth = _NoExtrinsicTruth(split)
    for scene, indices in frames.items():
        cfar_counts, gt_counts, lidar_counts, rah_widths, bev_widths, no_extrinsic = [], [], [], [], [], []
        for k, index in enumerate(indices):
            cube = samples_to_cube(split.adc(index), builder.config.waveform)
            power = builder.power(cube)
            points = detector.detect(cube)
            bev = np.asarray(split.bev[index])
            cfar_counts.append(len(points))
            gt_counts.append(int(bev.sum()))
            lidar_counts.append(len(split.lidar(index)))
            if wrong_truth.available:
                no_extrinsic.append(frame_metrics(points[:, :2], wrong_truth.points(index)))
            rah_widths += half_power_widths_deg(power, column_deg)
            bev_widths += structure_widths_deg(bev, column_deg)
            if k == len(indices) // 2:
                examples.append((scene, index, builder.normalize(power), bev, points))
        rows = np.flatnonzero(split.scenes() == scene)
        auc = pixel_auc(np.asarray(split.rah[rows], dtype=np.float32), np.asarray(split.bev[rows]))
        summary = result.summary(method.name, scene)
        column = paper_column(scene)
        paper = PAPER_TABLE_I.get(column, {}).get("OS-CFAR") if column else None
        scenes[scene] = {
            "frames": len(indices),
            "simulated_os_cfar": {
                "chamfer_m": summary.chamfer_m,
                "hausdorff_m": summary.hausdorff_m,
                "f_score": summary.f_score,
            },
            "paper_scene": column,
            "paper_os_cfar": dict(zip(("chamfer_m", "hausdorff_m", "f_score"), paper)) if paper else None,
            "os_cfar_vs_target_without_extrinsic": _summary_dict(summarize(no_extrinsic)) if no_extrinsic else None,
            "os_cfar_points_per_frame": float(np.mean(cfar_counts)),
            "bev_pixels_per_frame": float(np.mean(gt_counts)),
            "lidar_points_per_frame": float(np.mean(lidar_counts)),
            "rah_half_power_width_deg": float(np.mean(rah_widths)) if rah_widths else math.nan,
            "rah_bev_pixel_auc": auc,
            "bev_structure_width_deg": float(np.mean(bev_widths)) if bev_widths else math.nan,
        }
    overall = result.summary(method.name)
    report = {
        "dataset": str(root),
        "split": split_name,
        "cfar_params": asdict(detector.params),
        "array_rayleigh_resolution_deg": rayleigh_deg,
        "grid_column_deg": column_deg,
        "scenes": scenes,
        "all": {
            "frames": overall.num_frames,
            "chamfer_m": overall.chamfer_m,
            "hausdorff_m": overall.hausdorff_m,
            "f_score": overall.f_score,
        },
    }
    out_dir = Path(out_dir)
    paths = write_report(
        result, out_dir, f"OS-CFAR on {root} ({split_name}), CD / HD in metres, F-score at 0.1 m", {"realism": report}
    )
    (out_dir / "realism.json").write_text(json.dumps(report, indent=2))
    (out_dir / "realism.md").write_text(realism_markdown(report))
    paths["realism_png"] = save_realism_figure(out_dir / "realism.png", report, examples, grid)
    paths["realism_md"] = out_dir / "realism.md"
    report["paths"] = {k: str(v) for k, v in paths.items()}
    return report


def _f(value, digits=3) -> str:
    return "-" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.{digits}f}"


def realism_markdown(report: dict) -> str:
    lines = [
        f"# OS-CFAR on simulated data vs the paper ({report['dataset']}, {report['split']} split)",
        "",
        "CD / HD in metres, F-score at 0.1 m; ground truth = BEV target pixels > 0.5.",
        "",
        "| scene | frames | sim CD | sim HD | sim F | sim, no extrinsic: CD / HD / F | paper scene | paper CD | paper HD | paper F | CFAR pts/frame | LiDAR pts/frame | BEV px/frame | RAH -3 dB width (deg) | BEV width (deg) | RAH->BEV pixel AUC |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for scene, s in report["scenes"].items():
        sim, paper = s["simulated_os_cfar"], s["paper_os_cfar"] or {}
        wrong = s.get("os_cfar_vs_target_without_extrinsic")
        wrong_text = f"{_f(wrong['chamfer_m'])} / {_f(wrong['hausdorff_m'])} / {_f(wrong['f_score'])}" if wrong else "-"
        lines.append(
            f"| {scene} | {s['frames']} | {_f(sim['chamfer_m'])} | {_f(sim['hausdorff_m'])} | {_f(sim['f_score'])} | {wrong_text} | "
            f"{s['paper_scene'] or '-'} | {_f(paper.get('chamfer_m'))} | {_f(paper.get('hausdorff_m'))} | {_f(paper.get('f_score'))} | "
            f"{s['os_cfar_points_per_frame']:.0f} | {s['lidar_points_per_frame']:.0f} | {s['bev_pixels_per_frame']:.0f} | "
            f"{_f(s['rah_half_power_width_deg'], 1)} | {_f(s['bev_structure_width_deg'], 1)} | {_f(s['rah_bev_pixel_auc'], 2)} |"
        )
    a = report["all"]
    lines += [
        f"| all | {a['frames']} | {_f(a['chamfer_m'])} | {_f(a['hausdorff_m'])} | {_f(a['f_score'])} | | | | | | | | | | | |",
        "",
        f"Array Rayleigh resolution at boresight: {report['array_rayleigh_resolution_deg']:.1f} deg; grid column "
        f"{report['grid_column_deg']:.2f} deg.",
        "",
        "'no extrinsic': the same OS-CFAR points against a BEV target built from the LiDAR scan taken as if it were in the "
        "radar frame, as the paper's released code did (ColoRadar's OS1 is yawed about 178 deg from the radar), for "
        "simulated datasets whose scans can be regenerated.",
    ]
    return "\n".join(lines) + "\n"


def save_realism_figure(path: Path, report: dict, examples, grid) -> Path:
    from ..plotting import bev_panel, polar_panel, pyplot, save_png

    plt = pyplot()
    rows = len(examples) + 1
    fig, axes = plt.subplots(rows, 2, figsize=(12, 4.4 * rows), squeeze=False)
    for ax_row, (scene, index, rah, bev, points) in zip(axes, examples):
        polar_panel(ax_row[0], rah, grid, f"{scene} frame {index}: RAH", vmin=0, vmax=1)
        truth = grid.image_to_points(np.asarray(bev, dtype=np.float32), 0.5)
        bev_panel(
            ax_row[1],
            grid,
            "BEV target vs OS-CFAR",
            clouds=[(truth, "BEV target", "0.6", 2), (points, "OS-CFAR", "tab:red", 6)],
        )
    ax_metric, ax_stats = axes[-1]
    scenes = list(report["scenes"])
    x = np.arange(len(scenes))
    sim_f = [report["scenes"][s]["simulated_os_cfar"]["f_score"] for s in scenes]
    sim_cd = [report["scenes"][s]["simulated_os_cfar"]["chamfer_m"] for s in scenes]
    paper_f = [(report["scenes"][s]["paper_os_cfar"] or {}).get("f_score", np.nan) for s in scenes]
    paper_cd = [(report["scenes"][s]["paper_os_cfar"] or {}).get("chamfer_m", np.nan) for s in scenes]
    ax_metric.bar(x - 0.2, sim_cd, 0.4, label="simulated CD (m)")
    ax_metric.bar(x + 0.2, paper_cd, 0.4, label="paper CD (m)")
    twin = ax_metric.twinx()
    twin.plot(x, sim_f, "ko-", label="simulated F")
    twin.plot(x, paper_f, "ks--", label="paper F")
    twin.set_ylim(0, max(0.3, np.nanmax(sim_f + paper_f) * 1.2))
    ax_metric.set_xticks(x, scenes, rotation=20)
    ax_metric.set_title("OS-CFAR: simulated vs paper Table I")
    ax_metric.legend(loc="upper left", fontsize=7)
    twin.legend(loc="upper right", fontsize=7)
    rah_w = [report["scenes"][s]["rah_half_power_width_deg"] for s in scenes]
    bev_w = [report["scenes"][s]["bev_structure_width_deg"] for s in scenes]
    ax_stats.bar(x - 0.2, rah_w, 0.4, label="RAH -3 dB width")
    ax_stats.bar(x + 0.2, bev_w, 0.4, label="BEV structure width")
    ax_stats.axhline(report["array_rayleigh_resolution_deg"], color="k", ls=":", label="array resolution")
    ax_stats.set_xticks(x, scenes, rotation=20)
    ax_stats.set_ylabel("azimuth width (deg)")
    ax_stats.set_title("angular smearing")
    ax_stats.legend(fontsize=7)
    fig.tight_layout()
    return save_png(fig, path, dpi=80)
