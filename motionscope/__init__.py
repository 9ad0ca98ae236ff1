"""motionscope: joints to SMPL-X, FSQ motion tokens, rubric judges and rating studies, with an OpenGL viewer.

The installed package maps the repository's folders under one name:
``motionscope.engine`` (computation, no GL), ``motionscope.viewer`` (drawing and input),
``motionscope.shaders`` (GLSL), ``motionscope.assets_procedural`` (generated assets) and
``motionscope.cli`` (the ``motionscope`` command).
"""

__version__ = "0.1.0"
