"""`tetwear compare`: one scene run with the tetrahedral wall and with the surface wall (the thesis's
baseline), everything else the same (particles, seeds, contact and wear parameters, motion), and
what differs between them.

The scene's tet and surface walls (all bars of a screen alike) become each model in turn; removed
volumes are their sum. The profile is taken on one of them (its only wearable wall, the wall of its
first section, or --wall) along a section on that wall (the first, or --section). The other
model's wall is derived from the same geometry: a surface wall from the boundary of the tet
wall's mesh (same .geo, same element size: the initial surfaces are identical) or from a structured
surface (--surface-structured plate|grizzly_bar, in the same placement); a tet wall from the
surface wall's .geo (or --tet-geo for a structured surface).

Each model runs in its own process (tetwear.experiments.measured), so its wall time, ms per step and peak
memory are its own. Written to --out:
    tet/, surface/            the two runs (scene.toml as run, stats.csv, sections, run.log, cost.json)
    removed_volume.csv/.png   removed volume (and the run's Archard debris) against time, both models
    profile.csv/.png          initial and worn profiles along the section (thesis Fig. 6.2), depths
    compare.json              costs, final volumes, RMS and maximum depth difference of the profiles
"""
from __future__ import annotations

import copy
import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tetwear.experiments import knobs as kn
from tetwear.errors import InputError, Raw, SceneError
from tetwear.fsutil import atomic_write_text
from tetwear.model.walls.base import REMOVED_VOLUME
from tetwear.model.scene import read_toml
from tetwear.experiments.sweep import SCENE_FILE, run_meta

MODELS = ("tet", "surface")


@dataclass
class CompareSetup:
    file: str
    out: Path
    wall: int
    section: dict
    scenes: dict = field(default_factory=dict)      # model -> Scene
    until: float | None = None


def prepare(scene_path, out_dir, *, wall: int | None = None, section: str | None = None,
            surface_structured: str | None = None, segments=None, tet_geo=None, solver: str | None = None,
            vtu: bool = False, until: float | None = None) -> CompareSetup:
    """Validates the scene and both models' scenes (nothing is written before all are valid)."""
    from tetwear.model.scene import Scene
    from tetwear.experiments.sweep import section_info
    raw, base_dir = read_toml(scene_path, "scene")
    file = str(scene_path)
    base = Scene(raw, file, base_dir)
    w = kn.wearable_wall(raw, file, wall, "--wall" if wall is not None else "walls")
    sections = [s for s in base.output["sections"] if s["wall"] == w]
    if section is not None:
        sections = [s for s in sections if (s["name"] or f"wall{w}") == section]
    if not sections:
        raise SceneError(file, "output.sections",
                         f"a [[output.sections]] entry on walls[{w}]" + (f" named {section!r}" if section else "")
                         + " (the section the worn profiles are compared along)", Raw("none"))
    if tet_geo is not None:
        tet_geo = str(Path(tet_geo).resolve())
        if not Path(tet_geo).is_file():
            raise InputError(tet_geo, "--tet-geo", "an existing .geo or .msh file", Raw("no such file"))
    setup = CompareSetup(file, Path(out_dir), w, {}, until=until)
    for model in MODELS:
        r = copy.deepcopy(raw)
        for i in kn.wearable_walls(raw):      # every bar of a screen becomes the same model
            key = f"walls[{i}]"
            if model == "tet":
                r["walls"][i] = kn.convert_wall(raw["walls"][i], "tet", file, key, tet_geo=tet_geo)
            else:
                r["walls"][i] = kn.convert_wall(raw["walls"][i], "surface", file, key,
                                                surface_structured=surface_structured, segments=segments)
                if solver is not None:
                    r["walls"][i]["solver"] = solver
        if not vtu:
            r.setdefault("output", {})["vtu"] = False
        r["name"] = f"{base.name} ({model} wall)"
        try:
            setup.scenes[model] = Scene(r, file, base_dir)
        except SceneError as e:
            raise SceneError(file, f"{e.key} (of the derived {model} wall)", e.expected, e.got, e.hint) from None
    setup.section = section_info(setup.scenes["tet"], w, section)
    return setup


def run(setup: CompareSetup, echo=print, reuse: bool = False) -> dict:
    """Runs both models one after the other (each alone on the machine, for fair costs). reuse:
    keep a model's earlier run in the output folder when it ran exactly the same resolved scene."""
    from tetwear.experiments.measured import COST_FILE, MeasuredRunError, run_measured
    costs = {}
    for model in MODELS:
        d = setup.out / model
        resolved = setup.scenes[model].resolved_toml()
        if (reuse and (d / COST_FILE).is_file() and (d / SCENE_FILE).is_file()
                and (d / SCENE_FILE).read_text(encoding="utf-8") == resolved):
            costs[model] = json.loads((d / COST_FILE).read_text())
            echo(f"reusing the {model} run in {d}")
            continue
        d.mkdir(parents=True, exist_ok=True)
        atomic_write_text(d / SCENE_FILE, resolved)
        echo(f"running the {model} wall ...")
        try:
            costs[model] = run_measured(d / SCENE_FILE, d, until=setup.until)
        except MeasuredRunError as e:
            raise InputError(d / SCENE_FILE, f"the {model} run", "a run that finishes", Raw(str(e))) from None
        c = costs[model]
        echo(f"  {model}: {c['wall_s']:.1f} s wall ({c['build_s']:.1f} s build), {c['ms_per_step']:.3g} ms/step, "
             f"{c['peak_rss_mb']:.0f} MB peak")
    return costs


def _series(folder: Path, wall: int):
    """(time, removed volume of all wearable walls, run's Archard debris, all stats columns)."""
    from tetwear.experiments.tradeoff import read_stats, walls_total
    st = read_stats(folder)
    v = walls_total(st, REMOVED_VOLUME)
    if v is None:
        raise InputError(folder / "stats.csv", REMOVED_VOLUME, "a removed-volume column of the wearable walls",
                         Raw("none"))
    return st["time_s"], v, st.get("total_debris_m3"), st


def analyse(setup: CompareSetup, costs: dict) -> dict:
    """Removed volume and profiles of the two runs: CSVs, PNGs and compare.json."""
    from tetwear.experiments import tradeplots
    from tetwear.post.profiles import compare_depths, run_profile
    out, w = setup.out, setup.wall
    meta = {m: run_meta(setup.scenes[m], w) for m in MODELS}
    series, finals, extra = {}, {}, {}
    for m in MODELS:
        t, v, debris, st = _series(out / m, w)
        series[m] = (t, v, debris)
        finals[m] = {"time_s": float(t[-1]), "removed_volume_m3": float(v[-1]),
                     "total_debris_m3": float(debris[-1]) if debris is not None else math.nan}
        for col in ("holes", "solver_failures", "removed_elements", "updates"):
            from tetwear.experiments.tradeoff import walls_total
            c = walls_total(st, col)
            if c is not None:
                extra.setdefault(m, {})[col] = float(c[-1])
    # removed_volume.csv on the tet run's output times (both runs write at the same steps)
    t = series["tet"][0]
    cols = {"time_s": t}
    for m in MODELS:
        tm, v, debris = series[m]
        cols[f"{m}_removed_volume_m3"] = np.interp(t, tm, v)
        if debris is not None:
            cols[f"{m}_total_debris_m3"] = np.interp(t, tm, debris)
    _write_csv(out / "removed_volume.csv", cols)
    name = setup.scenes["tet"].name.replace(" (tet wall)", "")
    tradeplots.removed_volume_plot(series, out / "removed_volume.png", f"{name}: removed volume")

    sec = setup.section
    prof_t, frame, time_t = run_profile(out / "tet", sec, meta["tet"]["motion"], meta["tet"]["gravity_m_s2"])
    prof_s, _, _ = run_profile(out / "surface", sec, meta["surface"]["motion"], meta["surface"]["gravity_m_s2"],
                               frame=frame, grid_u=prof_t.u)
    diff = compare_depths(prof_t.depth, prof_s.depth)
    init_diff = compare_depths(prof_t.w0, prof_s.w0)
    _write_csv(out / "profile.csv", {"u_m": prof_t.u, "initial_w_m": prof_t.w0, "initial_bottom_w_m": prof_t.bottom0,
                                     "tet_w_m": prof_t.w, "surface_w_m": prof_s.w,
                                     "tet_depth_m": prof_t.depth, "surface_depth_m": prof_s.depth})
    tradeplots.profile_plot(prof_t.u, prof_t.w0, {"tet": prof_t.w, "surface": prof_s.w}, out / "profile.png",
                            f"{name}: section {sec['label']} at t = {time_t:.4g} s", bottom=prof_t.bottom0)
    doc = {"scene": str(Path(setup.file).resolve()), "wall": w, "section": sec,
           "frame": {"origin_m": frame.origin.tolist(), "u": frame.u.tolist(), "w": frame.w.tolist()},
           "models": {m: {"knobs": meta[m]["params"], "cost": costs[m], **finals[m], **extra.get(m, {}),
                          "max_depth_m": float(np.nanmax(prof_t.depth if m == "tet" else prof_s.depth))}
                      for m in MODELS},
           "profile": {**diff, "initial_rms_difference_m": init_diff["rms_depth_difference_m"],
                       "time_s": time_t},
           "files": ["removed_volume.csv", "removed_volume.png", "profile.csv", "profile.png"]}
    from tetwear.experiments.tradeoff import clean_json
    atomic_write_text(out / "compare.json", json.dumps(clean_json(doc), indent=1) + "\n")
    return doc


def _write_csv(path, cols: dict):
    buf = io.StringIO()
    keys = list(cols)
    buf.write(",".join(keys) + "\n")
    np.savetxt(buf, np.column_stack([np.asarray(cols[k], float) for k in keys]), delimiter=",", fmt="%.10g")
    atomic_write_text(path, buf.getvalue())


def report(doc: dict) -> str:
    lines = [f"{'':24}{'tet':>14}{'surface':>14}"]

    def row(label, get, fmt="{:.4g}"):
        vals = []
        for m in MODELS:
            v = get(doc["models"][m])
            vals.append("-" if v is None or (isinstance(v, float) and math.isnan(v)) else fmt.format(v))
        lines.append(f"{label:24}{vals[0]:>14}{vals[1]:>14}")
    row("removed volume (mm^3)", lambda d: d["removed_volume_m3"] * 1e9)
    row("Archard debris (mm^3)", lambda d: d["total_debris_m3"] * 1e9)
    row("max depth (mm)", lambda d: d["max_depth_m"] * 1e3, "{:.3f}")
    row("wall time (s)", lambda d: d["cost"]["wall_s"], "{:.2f}")
    row("  of which build (s)", lambda d: d["cost"]["build_s"], "{:.2f}")
    row("ms per step", lambda d: d["cost"]["ms_per_step"], "{:.4g}")
    row("peak memory (MB)", lambda d: d["cost"]["peak_rss_mb"], "{:.0f}")
    p = doc["profile"]
    lines.append(f"profile along section {doc['section']['label']} at t = {p['time_s']:.4g} s: RMS depth difference "
                 f"{p['rms_depth_difference_m'] * 1e3:.4g} mm, max {p['max_depth_difference_m'] * 1e3:.4g} mm "
                 f"({p['points']} points; initial profiles differ by {p['initial_rms_difference_m'] * 1e3:.3g} mm RMS)")
    return "\n".join(lines)
