"""Gear tooth and gear-pair geometry: involute gears, contact lines, mesh slices, mesh phasing.

See ``docs/involute.md`` for the conventions (frames, drive sense, mesh position ``theta*``).
"""

from gearsim.elements.geometry.involute import GearGeometry, involute_function, inverse_involute
from gearsim.elements.geometry.gear_pair import ContactLines, GearPair, PlaneOfAction
from gearsim.elements.geometry.phasing import (MeshSite, compound_mesh_phase, mesh_cycle_position,
                                      reference_rotation, relative_mesh_phase)
from gearsim.elements.geometry.iso6336_stiffness import IsoToothStiffness, iso6336_tooth_stiffness
from gearsim.elements.geometry.mesh_slices import (ConstantStiffness, IsoStiffness, MeshSlices,
                                          TabulatedStiffness, slice_contact_lines)

__all__ = ["GearGeometry", "involute_function", "inverse_involute", "GearPair", "PlaneOfAction",
           "ContactLines", "MeshSite", "reference_rotation", "mesh_cycle_position",
           "relative_mesh_phase", "compound_mesh_phase", "IsoToothStiffness",
           "iso6336_tooth_stiffness", "ConstantStiffness", "IsoStiffness", "TabulatedStiffness",
           "MeshSlices", "slice_contact_lines"]
