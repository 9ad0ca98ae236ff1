"""The web rating page: remote raters rate a study's motions in a browser, same store, same
guarantees as the desktop rating screen.

- ``server``: the Starlette app (``motionscope serve STORE``) -- the page, the JSON API and
  the motions in binary form, every API request signed in by a per-rater token;
- ``glsl_es``: the desktop shaders (``shaders/``) translated to GLSL ES 3.00 for WebGL2;
- ``motion_codec``: the compact binary form the page receives a motion in;
- ``static/``: the page itself (plain JavaScript + WebGL2).
"""
