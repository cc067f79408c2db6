"""The world model: scenes (rooms, doors, furniture), their geometry, and agents' beliefs."""

from cpartnr.scene.geometry import Geometry, WalkPath
from cpartnr.scene.models import Door, Furniture, Room, Scene, load_scene

__all__ = ["Door", "Furniture", "Geometry", "Room", "Scene", "WalkPath", "load_scene"]
