"""Component tables: the column schemas of particles and bonds."""

from components.bonds import Bonds
from components.contacts import Contacts, WallContacts, Walls
from components.particles import Particles

__all__ = ["Bonds", "Contacts", "Particles", "WallContacts", "Walls"]
