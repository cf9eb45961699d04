"""Do the two wall models give the same screen? (issue: agreement of the tetrahedral and the
triangle-surface bars on the vibrating screen.)

Flow, wear off: from one loaded-screen snapshot (tetwear.experiments.screen_case; by default the shipped steady
screen) the surface scene and the tet
scene run --flow-time s, and so does a replica of the surface scene whose insertion seed differs
(simulation.seed + 1): the replica's difference from the surface run is the statistical noise of the
flow (granular flow is chaotic: two runs that start alike part within a fraction of a second), the
yardstick for the tet run's difference. Measured: particles on the bars (mean over the run's second
half) and particles discharged (deleted below z = 0) during the run.

Wear, small K: both models run --wear-time s from the same snapshot with K = --coefficient and
acceleration --acceleration. The surface wall removes the debris as it comes (its solver's error is
reported); the tet wall removes whole elements, so its removed volume trails the debris by the debris
held in partly worn elements, at most the volume of the elements that hold any (the resolution
spread). Reported: debris, removed volume, held debris and that bound per model.

Outputs in --out: agreement.csv (samples of every run), agreement.png (and loaded_screen.npz with
--load-time).
"""
from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from tetwear.fsutil import atomic_write_bytes, atomic_write_text
from tetwear.post.pictures import png_bytes, pyplot

COLUMNS = ["run", "model", "wear", "time_s", "particles", "on_screen", "discharged", "wall_contacts",
           "removed_volume_m3", "debris_m3", "held_debris_m3", "pending_debris_m3", "volume_abs_error_m3"]


def _run(label, model, snap, duration_s, sample_s, overrides, log):
    from tetwear.experiments import screen_case as sc
    m = sc.start_from(sc.load_scene(model, overrides), snap)
    dt = float(m.sim.dt)
    total, every = int(round(duration_s / dt)), max(1, int(round(sample_s / dt)))
    d0 = m.sim.stats().deleted_particles
    rows = []

    def sample():
        f, w = sc.flow_measures(m), sc.wear_measures(m)
        f["discharged"] -= d0
        rows.append({"run": label, "model": model, "wear": "wear.enabled" not in overrides or overrides["wear.enabled"],
                     **f, **w})

    wall_s = sc.run_sampled(m, total, every, sample)
    log(f"  {label}: {total} steps in {wall_s:.0f} s")
    return m, rows


def tet_resolution_bound_m3(model) -> float:
    """Volume of the live elements of the tet bars that hold debris: the most a removal-mode wall can
    hold back (each such element goes once its debris reaches its volume)."""
    from tetwear.experiments import screen_case as sc
    total = 0.0
    for i in sc.BAR_WALLS:
        nodes, tets, fields = model.walls[i].volume()
        nodes, tets = np.asarray(nodes), np.asarray(tets, dtype=np.int64)
        frac = np.asarray(fields["debris_fraction"])
        hold = tets[frac > 0]
        if len(hold):
            a, b, c, d = (nodes[hold[:, k]] for k in range(4))
            total += float(np.abs(np.einsum("ij,ij->i", np.cross(b - a, c - a), d - a)).sum() / 6.0)
    return total


def flow_summary(rows, label):
    r = [x for x in rows if x["run"] == label]
    half = r[len(r) // 2:]
    on = np.array([x["on_screen"] for x in half], float)
    return {"on_screen_mean": float(on.mean()), "on_screen_std": float(on.std()), "discharged": int(r[-1]["discharged"])}


def run(out_dir, flow_time_s=1.0, wear_time_s=0.2, load_time_s=None, coefficient=1e-6, acceleration=100.0,
        sample_s=0.02, log=print) -> dict:
    from tetwear.experiments.studies.wear_coefficient import get_snapshot
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    snap, _, _ = get_snapshot(out, load_time_s, log)
    rows = []
    result = {"snapshot_time_s": snap.time_s, "snapshot_particles": int(len(snap.radius))}
    if flow_time_s > 0:
        from tetwear.experiments import screen_case as sc
        seed = sc.load_scene("surface").simulation["seed"]
        for label, model, extra in (("surface", "surface", {}), ("surface_replica", "surface", {"simulation.seed": seed + 1}),
                                    ("tet", "tet", {})):
            _, r = _run(label, model, snap, flow_time_s, sample_s, {"wear.enabled": False, **extra}, log)
            rows += r
        flow = {k: flow_summary(rows, k) for k in ("surface", "surface_replica", "tet")}
        result["flow"] = flow
    if wear_time_s > 0:
        wear = {}
        for model in ("surface", "tet"):
            m, r = _run(f"{model}_wear", model, snap, wear_time_s, sample_s,
                        {"wear.enabled": True, "wear.coefficient": coefficient, "wear.acceleration": acceleration}, log)
            rows += r
            f = r[-1]
            wear[model] = {"debris_m3": f["debris_m3"], "removed_volume_m3": f["removed_volume_m3"],
                           "held_debris_m3": f["held_debris_m3"], "solver_abs_error_m3": f["volume_abs_error_m3"],
                           "resolution_bound_m3": tet_resolution_bound_m3(m) if model == "tet" else 0.0}
        result["wear"] = wear
        result["wear_parameters"] = {"coefficient": coefficient, "acceleration": acceleration, "time_s": wear_time_s}
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    atomic_write_text(out / "agreement.csv", buf.getvalue())
    atomic_write_bytes(out / "agreement.png", figure(rows, result))
    return result


def figure(rows, result) -> bytes:
    plt = pyplot()
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.2), constrained_layout=True)
    styles = {"surface": ("C0", "-"), "surface_replica": ("C0", ":"), "tet": ("C3", "--"),
              "surface_wear": ("C0", "-"), "tet_wear": ("C3", "--")}
    for label in ("surface", "surface_replica", "tet"):
        r = [x for x in rows if x["run"] == label]
        if not r:
            continue
        col, ls = styles[label]
        t = [x["time_s"] for x in r]
        ax[0].plot(t, [x["on_screen"] for x in r], ls, color=col, label=label)
        ax[1].plot(t, [x["discharged"] for x in r], ls, color=col, label=label)
    ax[0].set_ylabel("particles on the bars")
    ax[1].set_ylabel("particles discharged since the snapshot")
    ax[0].set_title("flow, wear off")
    ax[1].set_title("discharge, wear off")
    for label in ("surface_wear", "tet_wear"):
        r = [x for x in rows if x["run"] == label]
        if not r:
            continue
        col, ls = styles[label]
        t = [x["time_s"] for x in r]
        ax[2].plot(t, [x["debris_m3"] for x in r], ":", color=col, label=f"{label}: debris")
        ax[2].plot(t, [x["removed_volume_m3"] for x in r], ls, color=col, label=f"{label}: removed")
        if label == "tet_wear":
            ax[2].plot(t, [x["removed_volume_m3"] + x["held_debris_m3"] for x in r], "-.", color=col, lw=0.8,
                       label="tet_wear: removed + held")
    if "wear_parameters" in result:
        p = result["wear_parameters"]
        ax[2].set_title(f"wear: K = {p['coefficient']:g}, a = {p['acceleration']:g}")
    ax[2].set_ylabel("volume (m$^3$)")
    for a in ax:
        a.set_xlabel("time since the snapshot (s)")
        a.grid(True, alpha=0.25)
        a.legend(fontsize=7)
    return png_bytes(fig, dpi=120)


def summary(result) -> str:
    lines = [f"snapshot t = {result['snapshot_time_s']:g} s, {result['snapshot_particles']} particles"]
    if "flow" in result:
        f = result["flow"]
        lines.append(f"{'flow (wear off)':18} {'on bars (mean, 2nd half)':>26} {'discharged':>11}")
        for k, v in f.items():
            lines.append(f"{k:18} {v['on_screen_mean']:18.1f} +- {v['on_screen_std']:5.1f} {v['discharged']:11d}")
        noise_on = abs(f["surface_replica"]["on_screen_mean"] - f["surface"]["on_screen_mean"])
        noise_q = abs(f["surface_replica"]["discharged"] - f["surface"]["discharged"])
        lines.append(f"tet - surface: on bars {f['tet']['on_screen_mean'] - f['surface']['on_screen_mean']:+.1f}, "
                     f"discharged {f['tet']['discharged'] - f['surface']['discharged']:+d}; replica - surface (noise): "
                     f"on bars {noise_on:.1f}, discharged {noise_q:d}")
    if "wear" in result:
        w = result["wear"]
        for k, v in w.items():
            lines.append(f"{k:8} debris {v['debris_m3']:.4e} m3, removed {v['removed_volume_m3']:.4e} m3, held "
                         f"{v['held_debris_m3']:.3e} m3, solver |error| {v['solver_abs_error_m3']:.2e} m3"
                         + (f", held bound (volume of elements holding debris) {v['resolution_bound_m3']:.3e} m3"
                            if k == "tet" else ""))
        if "surface" in w and "tet" in w:
            ds, dt_ = w["surface"]["debris_m3"], w["tet"]["debris_m3"]
            lines.append(f"debris tet / surface = {dt_ / ds:.4f}; removed tet / surface = "
                         f"{w['tet']['removed_volume_m3'] / max(w['surface']['removed_volume_m3'], 1e-300):.4f}")
    return "\n".join(lines)


def add_study_parser(sub):
    from tetwear.argtypes import positive_float
    p = sub.add_parser("screen-agreement", help="the vibrating screen with tet and surface bars: same flow (wear "
                                                 "off) and removed volumes (small K)?",
                       description=__doc__.split("\n\n")[0])
    p.add_argument("--out", required=True, metavar="DIR", help="folder for agreement.csv/png and the snapshot")
    p.add_argument("--flow-time", type=float, default=1.0, metavar="S", help="wear-off runs, s (0: skip; default 1)")
    p.add_argument("--wear-time", type=float, default=0.2, metavar="S", help="wear-on runs, s (0: skip; default 0.2)")
    p.add_argument("--load-time", type=positive_float, default=None, metavar="S",
                   help="fill the screen for S s here (default: the shipped steady screen, t = 4 s)")
    p.add_argument("--coefficient", type=positive_float, default=1e-6, help="K of the wear runs (default 1e-6)")
    p.add_argument("--acceleration", type=positive_float, default=100.0, help="a of the wear runs (default 100)")
    p.add_argument("--sample", type=positive_float, default=0.02, metavar="S", help="sampling interval (default 0.02 s)")
    p.set_defaults(func=_command)
    return p


def _command(args):
    from tetwear.errors import InputError
    for name in ("flow_time", "wear_time"):
        v = getattr(args, name)
        if not (v >= 0 and math.isfinite(v)):
            raise InputError("<command line>", f"--{name.replace('_', '-')}", "a time >= 0 in s", v)
    result = run(args.out, args.flow_time, args.wear_time, args.load_time, args.coefficient, args.acceleration,
                 args.sample)
    print(summary(result))
    return 0
