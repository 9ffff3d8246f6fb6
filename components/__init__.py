"""Component tables: the column schemas of particles and bonds."""

from viscobond.components.bonds import Bonds
from viscobond.components.cell import Cell
from viscobond.components.contacts import Contacts, MeshContacts, WallContacts, Walls
from viscobond.components.meshes import Meshes, Triangles
from viscobond.components.particles import Particles

__all__ = ["Bonds", "Cell", "Contacts", "MeshContacts", "Meshes", "Particles", "Triangles",
           "WallContacts", "Walls"]
