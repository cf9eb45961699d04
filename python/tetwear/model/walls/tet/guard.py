"""The tetrahedral wall's run-time guard (tetwear.model.stability.Monitor calls it every 1,000 steps
and before outputs): debris that finds no material behind the elements it wore (lost debris) may not exceed the
volume removed in the same window by more than TET_LOST_TO_REMOVED times it plus one element. Beyond
that one geometry update wears through more than the wall holds there, and the run stops with a
StabilityError naming wear.acceleration and its safe range: the range from the window's own quantities
(a x removed / (removed + lost)), then what the sliding-sphere strip measured for the wall's element size
and mode (STRIP_ACCELERATION; docs/collapse_mode.md, "Safe acceleration against element size"): the
largest a that ran there and, in the scale-free terms the guard computes itself, the window's debris per
update against the mean element volume."""
from __future__ import annotations

import math

from tetwear.errors import StabilityError

TET_LOST_TO_REMOVED = 1.0  # lost debris may not exceed removed volume (beyond one element)

# The sliding-sphere strip (meshes/sweeps/sliding_sphere_safe_acceleration.sweep.toml: sliding_sphere.toml
# run for STRIP_RUN_TIME_S, one stroke, update_interval_steps = 1), per mode, rows of
# (gmsh element size h in mm, the strip's cbrt(6 V) of its mean element in mm, the largest wear.acceleration
# that ran to the end below the first that the guard stopped, and that first one, or None if none stopped up
# to STRIP_LARGEST_A). The ladder is a = 1, 3, 5, 6, 7.4, 8.5, 10, 12, 15 (removal's 1 mm row also 12.25).
# Above STRIP_LARGEST_A the track itself wears deep into the 10 mm strip within the stroke (5.5 mm at a = 15
# on 4 mm elements, 6.4 mm at a = 30), so larger a were not tried. Near the boundary the outcome is not
# monotone in a: a run stops when one window's lost debris exceeds its removed volume, and such bursts come
# and go with the trajectory (before the overlap rule below: collapse, f = 1e-3, 1.5 mm: 8.5 stopped, 10-15
# ran; f = 0.25, 2 mm: 7.4 stopped, 8.5-15 ran). The collapse rows are those of the code that moves every
# pending face together, holding each node to a quarter of its element size per update, with the wall
# contacts' overlap rule (a continuing contact gains per step at most the overlap the sphere's own travel
# explains: Simulation::wall_contacts_of), remeasured on 2026-12-25 for collapse mode on every size and
# for removal on 1 mm; before that rule the debris the kicked sphere sent past the worn elements stopped
# collapse mode on 1 mm at 8.5 (f = 0 and 1e-3) and 6 (f = 0.25), on 1.5 mm at 8.5-15 and on 2 mm at
# 7.4 (f = 0.25). Runs longer than a stroke were
# measured only at smaller a (on the earlier code): 1 mm elements at a = 3 ran 1.2 s at f = 0 and 0.25, and
# at a = 1 the 1 mm strip runs the whole 2 s of sliding_sphere.toml at f = 0 and 1e-3; how far a long run's
# limit lies below the stroke's is not known.
STRIP_RUN_TIME_S = 0.4
STRIP_LARGEST_A = 15.0
_SIZES = ((4, 4.22), (3, 3.20), (2, 2.21), (1.5, 1.68), (1, 1.13))
STRIP_ACCELERATION = {
    "remove": [(h, c, 15, None) for h, c in _SIZES[:4]] + [(1, 1.13, 12.25, 15)],
    "collapse": [(h, c, 15, None) for h, c in _SIZES],
    "collapse f=1e-3": [(h, c, 15, None) for h, c in _SIZES[:4]] + [(1, 1.13, 12, 15)],
    "collapse f=0.25": [(h, c, 15, None) for h, c in _SIZES[:4]] + [(1, 1.13, 12, 15)],
}
# In scale-free terms, the debris per update (the stroke's mean, a x 1.03e-11 m^3) over the mean element
# volume at the last a that ran below a stop: 0.51 (1 mm, a = 12) in collapse mode at f = 1e-3 and 0.25,
# 0.52 in removal mode at 1 mm (12.25); collapse at f = 0 ran 0.64 (1 mm, 15). It is no single bound; the
# guard reports its own window's figure (the sliding speed, and so the debris rate, varies along the stroke).
STRIP_DOC = 'docs/collapse_mode.md, "Safe acceleration against element size"'


def element_size(volume_m3: float, count: int) -> float:
    """The size h of a wall's mean element from its volume and element count, h = cbrt(6 V / count):
    exact for the six Kuhn tets of a cube of edge h, 5-14% above gmsh's uniform size on the strip."""
    return (6.0 * volume_m3 / max(1, int(count))) ** (1.0 / 3.0)


def _mode_key(mode: str, move_fraction: float) -> tuple[str, str]:
    if mode != "collapse":
        return "remove", "removal mode"
    if move_fraction >= 0.1:
        return "collapse f=0.25", f"collapse mode (collapse_move_fraction = {move_fraction:g}; measured at 0.25)"
    if move_fraction > 0:
        return "collapse f=1e-3", f"collapse mode (collapse_move_fraction = {move_fraction:g}; measured at 0.001)"
    return "collapse", "collapse mode (collapse_move_fraction = 0)"


def measured_range(h_m: float, mode: str, move_fraction: float = 0.0, per_update: float | None = None) -> str:
    """What the strip measured for elements of size h_m (cbrt(6 V), as element_size gives it) in this mode,
    as one clause, with the window's debris per update over the mean element volume where given."""
    key, desc = _mode_key(mode, move_fraction)
    rows = STRIP_ACCELERATION[key]
    h_mm = h_m * 1e3
    h, c, ran, stopped = min(rows, key=lambda r: abs(math.log(r[1] / h_mm)))
    seen = (f"ran to a = {ran:g} and stopped at a = {stopped:g}" if stopped is not None else
            f"ran at every a up to {STRIP_LARGEST_A:g}, the largest tried")
    sizes = [r[1] for r in rows]
    outside = "" if min(sizes) / 1.2 <= h_mm <= max(sizes) * 1.2 else \
        f" (measured at cbrt(6 V) = {min(sizes):g}-{max(sizes):g} mm only)"
    text = (f"on the sliding-sphere strip, in runs of one stroke ({STRIP_RUN_TIME_S:g} s; longer runs may stop at "
            f"smaller a), elements of h = {h:g} mm "
            f"(cbrt(6 V) = {c:g} mm) in {desc} {seen}{outside}")
    if per_update is not None:
        text += f"; this window's debris per update was {per_update:.2g} of the mean element"
    return text + f"; see {STRIP_DOC}"


class TetGuard:
    def __init__(self, index: int, wall, monitor):
        self.index, self.wall, self.monitor = index, wall, monitor
        self.prev = wall.stats()

    def check(self, sim):
        w, i = self.wall, self.index
        st, prev = w.stats(), self.prev
        self.prev = st
        lost = st.lost_debris_m3 - prev.lost_debris_m3
        removed = st.removed_volume_m3 - prev.removed_volume_m3
        element = st.initial_volume_m3 / max(1, int(w.element_count))
        if lost > TET_LOST_TO_REMOVED * removed + element:
            a = self.monitor.acceleration()
            total = max(st.total_debris_m3 - prev.total_debris_m3, 1e-300)
            interval = int(w.update_interval_steps)
            h = element_size(st.initial_volume_m3, int(w.element_count))
            updates = int(st.updates) - int(prev.updates)
            per_update = total / max(1, updates) / element
            measured = measured_range(h, str(w.mode), float(w.collapse_move_fraction), per_update)
            raise StabilityError("wear.acceleration", a,
                                 f"wear.acceleration <= about {a * removed / (removed + lost):.2g} at "
                                 f"update_interval_steps = {interval}",
                                 f"walls[{i}] (tet): {lost / total:.0%} of the recent debris found no material behind "
                                 f"the elements it wore ({lost:.3g} m^3 lost against {removed:.3g} m^3 removed): one "
                                 f"update wears through more than the wall holds there", self.monitor.source,
                                 f"debris per update grows with acceleration x update interval; this wall's elements "
                                 f"are h = {h * 1e3:.2g} mm (cbrt(6 V) of the mean element); {measured}")
