"""Names the viewer offers on command lines and in menus, as plain Python.

The CLI builds its parsers from these without importing numpy or GL (``camera`` and
``motion_scene`` use the same tuples), so ``motionscope --help`` starts in a blink.
"""

#: name -> (yaw, pitch) in degrees. yaw 0 = camera on +Z; pitch > 0 = above the target.
PRESETS: dict[str, tuple[float, float]] = {
    "front": (0.0, 8.0),
    "side": (90.0, 8.0),
    "top": (0.0, 89.0),
    "three_quarter": (35.0, 15.0),
    "follow": (35.0, 15.0),
}
CAMERA_CHOICES = ("three_quarter", "front", "side", "top", "follow")
#: What a motion shows as: ``auto`` is the mesh for parameter motions, else the skeleton.
SHOW_CHOICES = ("auto", "mesh", "skeleton", "both")
#: One view with every motion, or views side by side.
LAYOUTS = ("single", "side-by-side")
