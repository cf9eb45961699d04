"""The tetrahedral wall's run-log lines: its fragments, through-holes that opened and holes that
closed again, in time order (fragments first at equal times). The engine reports the events as data
(fragments(), hole_events(), hole_closings()); the text is made here."""
from __future__ import annotations


def _at(p) -> str:
    return f"({p[0]:.4g}, {p[1]:.4g}, {p[2]:.4g}) m"


def event_lines(wall) -> list[str]:
    events = [(f["time_s"], f"t = {f['time_s']:.6g} s: fragment of {f['elements']} elements fell off, "
                            f"{f['volume_m3']:.4g} m^3 at body {_at(f['centroid_body'])}")
              for f in wall.fragments()]
    events += [(h["time_s"], f"t = {h['time_s']:.6g} s: through-hole {h['number']} opened at body "
                             f"{_at(h['position_body'])}") for h in wall.hole_events()]
    events += [(h["time_s"], f"t = {h['time_s']:.6g} s: through-hole {h['number']} closed at body "
                             f"{_at(h['position_body'])} ({h['holes_after']} open)") for h in wall.hole_closings()]
    return [text for _, text in sorted(events, key=lambda e: e[0])]
