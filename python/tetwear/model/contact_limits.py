"""What the engine's contact law and integrator allow, from the engine itself (core/contact_limits.h
has the numerics and their sources): the collision time, the deepest overlap of an impact, the
largest stable time step and the spring that sets it, the largest time step at which a collision
creates no energy, and the restitution a time step really gives. Functions of the contact
parameters (the [contact] table of a scene, as validated, or a _core.ContactParams) and of one
contact's sphere; tetwear.model.stability turns them into guards and messages.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np


def _core():
    from tetwear import _core as c   # the extension, imported only when a limit is computed
    return c


def __getattr__(name):
    # The engine's constants, read from the extension on first use (see core/contact_limits.h).
    if name in ("ENERGY_TOLERANCE", "ONSET_PHASES", "DEFAULT_DT_FRACTION"):
        return getattr(_core(), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def params(contact):
    """The engine's ContactParams of a validated [contact] table (a ContactParams passes through)."""
    c = _core()
    if isinstance(contact, c.ContactParams):
        return contact
    cp = c.ContactParams()
    cp.normal_model = getattr(c.NormalModel, contact["model"])
    cp.linear_scaling = getattr(c.LinearScaling, contact["linear_scaling"])
    for key, value in contact.items():
        if key not in ("model", "linear_scaling"):
            setattr(cp, key, value)
    return cp


def hertz(contact: dict) -> bool:
    return contact["model"] == "hertz_mindlin"


@dataclass(frozen=True)
class Sphere:
    radius_m: float
    density_kg_m3: float

    @cached_property
    def _native(self):
        return _core().SphereContact(self.radius_m, self.density_kg_m3)

    @property
    def mass_kg(self) -> float:
        return self._native.mass_kg

    @property
    def inertia_kg_m2(self) -> float:
        return self._native.inertia_kg_m2


@dataclass(frozen=True)
class Contact:
    """A sphere on a wall (pair False) or on an equal sphere."""
    sphere: Sphere
    pair: bool = False

    @cached_property
    def native(self):
        return _core().SphereContact(self.sphere.radius_m, self.sphere.density_kg_m3, self.pair)

    @property
    def eff_mass_kg(self) -> float:
        return self.native.eff_mass_kg

    @property
    def eff_radius_m(self) -> float:
        return self.native.eff_radius_m

    @property
    def crossing_overlap_m(self) -> float:
        """Overlap at which the sphere's centre reaches the partner's surface (wall) or the two
        centres meet (pair): beyond it the contact normal flips and the sphere passes through."""
        return self.native.crossing_overlap_m


# Display names of the springs that set a stability limit.
_SPRING_NAMES = {"normal": "normal", "tangential_rolling": "tangential/rolling", "torsion": "torsion"}


def impact_overlap_m(contact, c: Contact, speed_m_s: float) -> float:
    """Deepest overlap of a head-on impact at speed_m_s."""
    return _core().impact_overlap(params(contact), c.eff_mass_kg, c.eff_radius_m, float(speed_m_s))


def overlap_at(contact, eff_mass_kg, eff_radius_m, speed_m_s) -> np.ndarray:
    """Deepest overlap of head-on impacts, elementwise over arrays (broadcast)."""
    m, r, v = (np.ascontiguousarray(a, dtype=float).ravel()
               for a in np.broadcast_arrays(eff_mass_kg, eff_radius_m, speed_m_s))
    shape = np.broadcast_shapes(np.shape(eff_mass_kg), np.shape(eff_radius_m), np.shape(speed_m_s))
    return np.asarray(_core().impact_overlaps(params(contact), m, r, v)).reshape(shape)


def collision_time_s(contact, c: Contact, speed_m_s: float) -> float:
    """Duration of a binary collision at impact speed speed_m_s (the speed matters for Hertz)."""
    return _core().collision_time_at(params(contact), c.eff_mass_kg, c.eff_radius_m, float(speed_m_s))


def stability_limit_s(contact, c: Contact, speed_m_s: float = 1.0) -> tuple[float, str]:
    """(largest stable dt s, the spring that sets it)."""
    lim = _core().stability_limit(params(contact), c.native, float(speed_m_s))
    return lim.dt_s, _SPRING_NAMES[lim.spring.name]


def is_stable(contact, c: Contact, dt: float, speed_m_s: float = 1.0) -> bool:
    return _core().is_stable(params(contact), c.native, float(dt), float(speed_m_s))


def replay_restitution(contact, c: Contact, dt: float, speed_m_s: float = 1.0,
                       phases: int | None = None) -> np.ndarray:
    """Effective restitution (rebound / impact speed) of a head-on normal collision at speed_m_s,
    integrated with the engine's scheme and force law, for `phases` onsets (default ONSET_PHASES)
    spread evenly across one step."""
    core = _core()
    n = core.ONSET_PHASES if phases is None else int(phases)
    return np.asarray(core.replay_restitution(params(contact), c.native, float(dt), float(speed_m_s), n))


def energy_safe(contact, c: Contact, dt: float, speed_m_s: float = 1.0) -> bool:
    return _core().energy_safe(params(contact), c.native, float(dt), float(speed_m_s))


def energy_safe_limit_s(contact, c: Contact, speed_m_s: float = 1.0) -> float:
    """Largest dt below which no replayed collision comes back faster than 1 + ENERGY_TOLERANCE
    times its impact speed."""
    return _core().energy_safe_limit(params(contact), c.native, float(speed_m_s))
