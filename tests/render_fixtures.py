"""Fixtures the renderer's test modules share: one headless GL context and Renderer per module.

Import them into a test module (``from render_fixtures import ctx, renderer, current_context``);
``current_context`` is autouse, so importing it is enough.
"""

from __future__ import annotations

import pytest

from motionscope.viewer.context import create_headless_context
from motionscope.viewer.renderer import Renderer


@pytest.fixture(scope="module")
def ctx():
    context = create_headless_context()
    yield context
    context.release()


@pytest.fixture(autouse=True)
def current_context(ctx):
    # moderngl draws on whichever context is current; an in-process CLI run makes its own
    # context current, so make this module's one current again before each test.
    ctx.__enter__()
    yield


@pytest.fixture(scope="module")
def renderer(ctx):
    r = Renderer(ctx)
    yield r
    r.release()
