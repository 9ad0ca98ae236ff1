"""motionscope.viewer: everything that draws (OpenGL 3.3 core through moderngl) or takes input.

The rendering API, in the order a caller meets it:

- ``context``: ``create_headless_context()`` (EGL; Mesa llvmpipe without a GPU, no display
  needed), ``create_window()`` (glfw), ``OffscreenTarget`` (an FBO whose ``read()`` gives an
  (H, W, 3) uint8 image).
- ``scene``: data only, no GL. A ``Scene`` holds nodes with all their frames —
  ``SkeletonNode`` (joints as spheres, bones as capsules), ``BodyMeshNode`` (a skinned body),
  ``MarkersNode`` (points with per-point colours), ``LinesNode`` (e.g. ``error_vectors``
  coloured by length), ``AxesNode``, ``LabelsNode`` (text at points, ``joint_names``) — plus
  the ground grid and background.
- ``body`` / ``motion_scene``: nodes and scenes from a ``Motion`` and a ``BodyModel``
  (``motion_scene([motion], body_model)``, ``place_ground``).
- ``camera``: ``Camera`` (orbit / pan / zoom, presets ``front side top three_quarter
  follow``, ``project(points, size)``) and ``frame_camera(extents, aspect, preset)``, the one
  framing function every view uses (``Scene.extent()`` gives its input; no GL).
- ``renderer``: ``Renderer(ctx).render(scene, camera, frame, viewport=(x, y, w, h),
  target=fbo)``; call it once per viewport to put several scenes side by side
  (``layout_viewports``). Each node's frames are uploaded once; a frame is a uniform.
- ``programs``: GLSL loaded by name from ``motionscope.shaders`` with ``file:line`` errors,
  and ``to_glsl_es`` for WebGL2.
- ``testing``: reference-image comparison for tests.

The interactive app lives in ``viewer.ui``.
"""
