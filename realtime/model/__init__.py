"""Plain data and its files: rigs, takes and scenes. No GL and no solver here."""

from realtime.model.rig import Rig, load_rig, save_rig
from realtime.model.scene import Scene, SceneTrack, load_scene
from realtime.model.take import DriverKey, Take, Track, load_take, save_take

__all__ = [
    "DriverKey",
    "Rig",
    "Scene",
    "SceneTrack",
    "Take",
    "Track",
    "load_rig",
    "load_scene",
    "load_take",
    "save_rig",
    "save_take",
]
