"""NeighbourSearch: Verlet lists of candidate contacts, rebuilt when needed."""

from __future__ import annotations

import numpy as np

from viscobond.components.contacts import Contacts, WallContacts
from viscobond.engine.pipeline import flag, number
from viscobond.engine.system import System
from viscobond.systems.kernels.neighbour_search import max_displacement, verlet_pairs


def _lookup(sorted_keys, keys):
    """Index of each key in ``sorted_keys`` (-1 where absent)."""
    if len(sorted_keys) == 0:
        return np.full(len(keys), -1)
    at = np.minimum(np.searchsorted(sorted_keys, keys), len(sorted_keys) - 1)
    return np.where(sorted_keys[at] == keys, at, -1)


def _rebuild(table, keys, old_keys, **columns):
    """Replace the rows of ``table`` by ``columns``, carrying every other
    column over from the old row with the same key."""
    order = np.argsort(old_keys, kind="stable")
    found = _lookup(old_keys[order], keys)
    kept = found >= 0
    source = order[found[kept]]
    for c in table.schema:
        if c.name not in columns:
            values = c.empty(len(keys))
            values[kept] = table._data[c.name][source]
            columns[c.name] = values
    table.replace(**columns)


class NeighbourSearch(System):
    """Verlet lists of particle pairs whose surface gap is below ``skin`` [m]
    and of particles within ``skin`` of a wall, built with a numba cell list
    and rebuilt only when a particle or a wall has moved more than half the
    skin since the last build, or a bond broke. Bonded pairs are left out
    unless ``include_bonded`` (as MUSEN does). Every other column of the
    contact tables is carried over per pair across rebuilds, so the
    tangential contact history survives them. The list's buffer grows by
    itself; there is no overflow to handle.

    The search runs only when a later system reads its lists (a
    ContactForce); otherwise the plan drops it and it costs nothing.

    >>> NeighbourSearch(skin=1e-4)
    NeighbourSearch(skin=0.0001, include_bonded=False)
    """

    requires = ("particles",)
    provides = {"contacts": Contacts, "wall_contacts": WallContacts}
    restructures = ("contacts", "wall_contacts")
    writes = ("contacts.i", "contacts.j", "wall_contacts.wall", "wall_contacts.particle")
    on_demand = True

    def __init__(self, skin: float, include_bonded: bool = False, trigger=None):
        super().__init__(trigger)
        self.skin = number("NeighbourSearch.skin", skin)
        if not (np.isfinite(self.skin) and self.skin > 0):
            raise ValueError(f"NeighbourSearch.skin: must be finite and > 0, got {skin!r}")
        self.include_bonded = flag("NeighbourSearch.include_bonded", include_bonded)

    def skip_reason(self, tables):
        # what it reads depends on the tables the scene has
        reads = ["particles.position", "particles.radius"]
        if "bonds" in tables and not self.include_bonded:
            reads += ["bonds.i", "bonds.j", "bonds.intact"]
        if "walls" in tables:
            reads += ["walls.point", "walls.normal"]
        self.reads = tuple(reads)
        return super().skip_reason(tables)

    def __repr__(self):
        return f"NeighbourSearch(skin={self.skin!r}, include_bonded={self.include_bonded})"

    def run(self, view):
        p = view.particles
        contacts = view.contacts.table
        bonds = getattr(view, "bonds", None) if "bonds.intact" in self.reads else None
        walls = view.walls if "walls.point" in self.reads else None
        intact = -1 if bonds is None else int(np.count_nonzero(bonds.intact))
        last = contacts.build
        if last is not None and last["particles"] == len(p) and last["intact"] == intact:
            moved = max_displacement(p.position, last["position"])
            if walls is not None:
                moved = max(moved, max_displacement(walls.point, last["walls"]))
            if moved <= 0.5 * self.skin:
                return
        n = len(p)
        pairs, capacity = verlet_pairs(p.position, p.radius, self.skin,
                                       8 * n if last is None else last["capacity"])
        keys = pairs[:, 0] * n + pairs[:, 1]
        if bonds is not None and len(bonds.i):
            keep = bonds.intact
            bonded = np.sort(np.minimum(bonds.i[keep], bonds.j[keep]) * n
                             + np.maximum(bonds.i[keep], bonds.j[keep]))
            free = _lookup(bonded, keys) < 0
            pairs, keys = pairs[free], keys[free]
        _rebuild(contacts, keys, contacts.i * n + contacts.j, i=pairs[:, 0], j=pairs[:, 1])
        if walls is not None:
            table = view.wall_contacts.table
            gap = np.einsum("wpk,wk->wp", p.position[None] - walls.point[:, None], walls.normal)
            wall, particle = np.nonzero(gap - p.radius[None] < self.skin)
            _rebuild(table, wall * n + particle, table.wall * n + table.particle,
                     wall=wall, particle=particle)
        contacts.build = dict(
            particles=n, intact=intact, position=p.position.copy(), capacity=capacity,
            walls=None if walls is None else walls.point.copy(),
            count=1 if last is None else last["count"] + 1)
