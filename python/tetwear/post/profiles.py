"""Worn profiles from wall sections: the segments where a plane cuts a wall's surface
(section_<name>_XXXXX.csv, written by a run's [[output.sections]]) become a depth profile along the
section, and two profiles are compared by the RMS and maximum difference of their depths.

A section lies in its cutting plane. Its profile frame is (u, w): u the principal direction of the
initial section's points (along the plate, along the bar), w the in-plane normal to u pointing to
the particle side ("up": against gravity, in the wall's body frame). The profile is the upper
envelope w(u) of the segments, i.e. the surface the particles see from above; depth(u) =
w_initial(u) - w_worn(u) > 0 where material has gone. Where the worn section has no segment over u
(a hole through the wall) the depth is the initial thickness there, w_initial(u) - w_bottom(u).

Sections are written in the world frame; a moving wall's sections are taken back to its body
frame first (body_frame()), so profiles at different times are comparable.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

_TIME = re.compile(r"^#\s*time_s\s*=\s*(\S+)")


def read_section(path) -> tuple[float, np.ndarray]:
    """(time_s, segments #S x 6 [x0 y0 z0 x1 y1 z1]) of one section CSV."""
    path = Path(path)
    with open(path, encoding="utf-8") as f:
        first = f.readline()
    m = _TIME.match(first)
    time_s = float(m.group(1)) if m else math.nan
    seg = np.loadtxt(path, delimiter=",", comments="#", skiprows=2, ndmin=2)
    return time_s, seg.reshape(-1, 6)


def section_files(run_dir, name: str) -> list[Path]:
    """The section_<name>_XXXXX.csv files of a run, in output order."""
    pat = re.compile(rf"^section_{re.escape(name)}_(\d{{5,}})\.csv$")
    found = [(int(m.group(1)), p) for p in Path(run_dir).iterdir() if (m := pat.match(p.name))]
    return [p for _, p in sorted(found)]


def rotation_matrix(axis, angle_rad: float) -> np.ndarray:
    """Right-handed rotation about a unit axis (Rodrigues' formula)."""
    a = np.asarray(axis, float)
    a = a / np.linalg.norm(a)
    k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + math.sin(angle_rad) * k + (1.0 - math.cos(angle_rad)) * (k @ k)


def wall_pose(motion: dict, time_s: float):
    """(rotation R, translation T, centre C) of a validated [walls.motion] table at time_s, so that
    x_world = C + R (x_body - C) + T (core/motion.h Pose). The translation law is evaluated by the
    engine (the same law the run used); rotation is initial_angle + angular_speed t about axis."""
    angle = motion["initial_angle_rad"] + motion["angular_speed_rad_s"] * time_s
    rot = rotation_matrix(motion["axis"], angle)
    centre = np.asarray(motion["centre_m"], float)
    if motion["law"] == "none":
        return rot, np.zeros(3), centre
    from tetwear import _core as c
    d = np.asarray(motion["direction"], float)
    mo = c.Motion(direction=tuple(d / np.linalg.norm(d)), law=motion["law"], amplitude_m=motion["amplitude_m"],
                  frequency_hz=motion["frequency_hz"], speed_m_s=motion["speed_m_s"],
                  return_phase_rad=motion["return_phase_rad"])
    translation, _ = mo.pose(float(time_s))
    return rot, np.asarray(translation, float), centre


def is_static(motion: dict) -> bool:
    return motion["law"] == "none" and motion["angular_speed_rad_s"] == 0 and motion["initial_angle_rad"] == 0


def body_frame(segments: np.ndarray, motion: dict, time_s: float) -> np.ndarray:
    """World-frame segments of a wall with this motion at time_s -> its body frame."""
    if is_static(motion):
        return segments
    rot, trans, centre = wall_pose(motion, time_s)
    p = segments.reshape(-1, 3)
    body = centre + (p - trans - centre) @ rot   # R^T (x - T - C) + C, row vectors
    return body.reshape(-1, 6)


@dataclass
class ProfileFrame:
    """The (u, w) axes of a section: origin and unit vectors in the section plane (m)."""
    origin: np.ndarray
    u: np.ndarray
    w: np.ndarray

    def coords(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        d = np.asarray(points, float).reshape(-1, 3) - self.origin
        return d @ self.u, d @ self.w


def profile_frame(segments0: np.ndarray, normal, up) -> ProfileFrame:
    """The frame of a section from its initial segments: u along the principal direction of the
    length-weighted segment midpoints projected in the plane (its dominant component positive),
    w the in-plane normal to u turned towards `up`, origin on the highest initial point (w = 0)."""
    n = np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    if len(segments0) == 0:
        raise ValueError("the initial section is empty: the cutting plane misses the wall")
    a, b = segments0[:, :3], segments0[:, 3:]
    mid = 0.5 * (a + b)
    length = np.linalg.norm(b - a, axis=1) + 1e-300
    origin = (mid * length[:, None]).sum(0) / length.sum()
    d = mid - origin
    d = d - np.outer(d @ n, n)                        # in the plane
    cov = (d * length[:, None]).T @ d
    vals, vecs = np.linalg.eigh(cov)
    u = vecs[:, np.argmax(vals)]
    u = u - (u @ n) * n
    u /= np.linalg.norm(u)
    if u[np.argmax(np.abs(u))] < 0:
        u = -u                                        # u along the positive dominant axis
    w = np.cross(n, u)
    if w @ np.asarray(up, float) < 0:
        w = -w                                        # w towards the particles
    # origin on the initial top surface, so w is the height above the unworn surface
    _, w_top = ProfileFrame(origin, u, w).coords(np.vstack([a, b]))
    return ProfileFrame(origin + w * float(w_top.max()), u, w)


def envelope(segments: np.ndarray, frame: ProfileFrame, grid_u: np.ndarray, upper: bool = True) -> np.ndarray:
    """w(u) of the upper (or lower) envelope of the segments at each grid u; NaN where no segment
    spans u. Segments perpendicular to u (vertical sides) span no interval and are skipped."""
    out = np.full(len(grid_u), -np.inf if upper else np.inf)
    if len(segments):
        u0, w0 = frame.coords(segments[:, :3])
        u1, w1 = frame.coords(segments[:, 3:])
        keep = np.abs(u1 - u0) > 1e-12 * max(1.0, float(np.ptp(grid_u)))
        u0, u1, w0, w1 = u0[keep], u1[keep], w0[keep], w1[keep]
        lo, hi = np.minimum(u0, u1), np.maximum(u0, u1)
        # Chunks of segments keep the #chunk x #grid work arrays small.
        step = max(1, 2_000_000 // max(1, len(grid_u)))
        for s in range(0, len(u0), step):
            sl = slice(s, s + step)
            t = (grid_u[None, :] - u0[sl, None]) / (u1[sl] - u0[sl])[:, None]
            w = w0[sl, None] + t * (w1[sl] - w0[sl])[:, None]
            inside = (grid_u[None, :] >= lo[sl, None]) & (grid_u[None, :] <= hi[sl, None])
            if upper:
                out = np.maximum(out, np.where(inside, w, -np.inf).max(axis=0))
            else:
                out = np.minimum(out, np.where(inside, w, np.inf).min(axis=0))
    out[~np.isfinite(out)] = np.nan
    return out


@dataclass
class Profile:
    """A worn profile on a grid along a section: u (m), initial top w0, worn top w, depth (m)."""
    u: np.ndarray
    w0: np.ndarray
    w: np.ndarray
    depth: np.ndarray
    bottom0: np.ndarray


def grid_for(segments0: np.ndarray, frame: ProfileFrame, n: int = 400) -> np.ndarray:
    """n points over the initial section's extent in u, inset by 1e-6 of the length so the end
    points fall inside the end segments."""
    u0, _ = frame.coords(segments0[:, :3])
    u1, _ = frame.coords(segments0[:, 3:])
    lo, hi = min(u0.min(), u1.min()), max(u0.max(), u1.max())
    inset = 1e-6 * (hi - lo)
    return np.linspace(lo + inset, hi - inset, n)


def depth_profile(segments0: np.ndarray, segments: np.ndarray, frame: ProfileFrame, grid_u: np.ndarray) -> Profile:
    w0 = envelope(segments0, frame, grid_u, upper=True)
    bottom0 = envelope(segments0, frame, grid_u, upper=False)
    w = envelope(segments, frame, grid_u, upper=True)
    # A hole (no worn surface over u where there was material) counts as worn through.
    through = np.isnan(w) & np.isfinite(w0)
    w = np.where(through, bottom0, w)
    return Profile(grid_u, w0, w, w0 - w, bottom0)


def compare_depths(depth_a: np.ndarray, depth_b: np.ndarray) -> dict:
    """RMS and maximum |depth_a - depth_b| (m) over the grid points where both are defined."""
    ok = np.isfinite(depth_a) & np.isfinite(depth_b)
    if not ok.any():
        return {"rms_depth_difference_m": math.nan, "max_depth_difference_m": math.nan, "points": 0}
    diff = depth_a[ok] - depth_b[ok]
    return {"rms_depth_difference_m": float(np.sqrt(np.mean(diff ** 2))),
            "max_depth_difference_m": float(np.max(np.abs(diff))), "points": int(ok.sum())}


def up_direction(gravity) -> np.ndarray:
    """The particle side for profiles: against gravity (or +z without gravity)."""
    g = np.asarray(gravity, float)
    return -g / np.linalg.norm(g) if np.linalg.norm(g) > 0 else np.array([0.0, 0.0, 1.0])


def run_profile(run_dir, section: dict, motion: dict, gravity, grid_n: int = 400,
                frame: ProfileFrame | None = None, grid_u: np.ndarray | None = None, index: int = -1):
    """The depth profile of output `index` (default the last) of a run's section, in the wall's
    body frame, against the run's first output. section: a validated [[output.sections]] table
    plus its file label under "label". Returns (profile, frame, time_s)."""
    files = section_files(run_dir, section["label"])
    if not files:
        raise FileNotFoundError(f"{run_dir}: no section_{section['label']}_XXXXX.csv files")
    t0, s0 = read_section(files[0])
    t, s = read_section(files[index])
    s0 = body_frame(s0, motion, t0)
    s = body_frame(s, motion, t)
    normal = np.asarray(section["normal"], float)
    up = up_direction(gravity)
    if not is_static(motion):   # plane normal and up direction in the body frame at t = 0
        rot, _, _ = wall_pose(motion, t0)
        normal, up = rot.T @ normal, rot.T @ up
    if frame is None:
        frame = profile_frame(s0, normal, up)
    if grid_u is None:
        grid_u = grid_for(s0, frame, grid_n)
    return depth_profile(s0, s, frame, grid_u), frame, t
