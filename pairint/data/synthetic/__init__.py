"""Synthetic demo scenes: pairint's embedded default dataset, written in the JRDB social label format.

A camera drawn per scene from ``generator.camera_profiles`` (a lawnmower's or a service robot's, a 360-degree
panorama, a wall, lobby or ceiling camera: height, field of view, tilt, image size, frame rate, optional
ego-motion) looks at a textured ground plane.  Articulated people stand, walk and sit on it in metres; their
boxes are the bounding boxes of the projected figures, with annotation noise.  Groups of ``group_size`` (2-6 by
default) walk, stand or sit together, some forming or breaking up in view; single walkers (some passing close
to or through groups, some alongside a walking group, some heading straight toward or away from the camera),
standing loners and strangers on a group's bench are the hard negatives.  Every pair inside a group is labelled
with the group's type, and a group forming or breaking up with its own label (joining / split up) around the
moment it does; no other pair is labelled.

The work is split in two so labels can be checked without drawing a pixel:

* :func:`simulate_scene` -> :class:`SimScene` (camera per frame, agents, per-frame projected figures and boxes),
* :func:`scene_labels` -> the JRDB JSON dict, :func:`render_frame` -> an image.

Frame stems count ticks of ``generator.base_fps``; a scene shown at a lower rate skips ticks, so
``time = int(stem) / base_fps`` holds in every scene.
"""

from pairint.data.synthetic.bodies import Agent, Figure, Shape
from pairint.data.synthetic.camera import Camera
from pairint.data.synthetic.config import (EVENT_LABELS, GENERATOR_VERSION, IMAGES_DIR, LABELS_DIR, MARKER,
                                           OCCLUSION_NAMES, SECOND_KEY, TOGETHER, config_hash, scene_name)
from pairint.data.synthetic.labels import scene_labels
from pairint.data.synthetic.motion import Bench, SimScene, simulate_scene
from pairint.data.synthetic.render import render_frame
from pairint.data.synthetic.writer import demo_command, ensure_demo_scenes, generate_demo_scenes

__all__ = [
    "EVENT_LABELS", "GENERATOR_VERSION", "IMAGES_DIR", "LABELS_DIR", "MARKER", "OCCLUSION_NAMES", "SECOND_KEY",
    "TOGETHER", "Agent", "Bench", "Camera", "Figure", "SimScene", "Shape", "config_hash", "demo_command",
    "ensure_demo_scenes", "generate_demo_scenes", "render_frame", "scene_labels", "scene_name", "simulate_scene",
]
