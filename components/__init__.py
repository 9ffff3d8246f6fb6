"""Component tables: the column schemas of particles and bonds."""

from viscobond.components.bonds import Bonds
from viscobond.components.contacts import Contacts, WallContacts, Walls
from viscobond.components.particles import Particles

__all__ = ["Bonds", "Contacts", "Particles", "WallContacts", "Walls"]
