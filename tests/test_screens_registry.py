"""The screen registry: every module of viewer/ui/screens/ registers itself under its own
name, and a registered screen opens with its panel and layout."""

from __future__ import annotations

import pkgutil

import pytest
from rating_fixtures import small_spec

from motionscope.engine.rating.alignment_view import AlignmentView
from motionscope.engine.rating.session import RatingSession
from motionscope.engine.rating.store import Store
from motionscope.engine.token_session import TokenSession
from motionscope.viewer.ui import screens
from motionscope.viewer.ui.panel import Panel
from motionscope.viewer.ui.screens import registry
from motionscope.viewer.ui.screens.fit_debugger import FitDebugger


def test_every_screen_module_registers_itself_under_its_own_name():
    names = {info.name for info in pkgutil.iter_modules(screens.__path__)}
    helpers = {name for name in names if name.startswith("_")}  # a screen's drawing split out: not screens
    assert "_fit_plots" in helpers
    modules = names - helpers - {"registry", "common"}
    found = registry.available()
    assert set(found) == {m.replace("_", "-") for m in modules}
    assert {"fit-debugger", "rating", "alignment", "token-scrubber"} <= set(found)
    for name, entry in found.items():
        assert registry.get(name) is entry


def test_each_screen_builds_its_panel_for_its_model(tmp_path, tiny_tokenizer, default_body):
    from motionscope.cli.demo import demo_motion

    walk = demo_motion(default_body, "walk").slice(0, 30)
    with Store(tmp_path / "r.db", create=True) as store:
        store.create_study(small_spec(n_items=2, methods=("m_one", "m_two"), raters=("ann",)))
        models = {
            "fit-debugger": FitDebugger(),
            "rating": RatingSession(store, rater="ann"),
            "alignment": AlignmentView(store),
            "token-scrubber": TokenSession(tiny_tokenizer, default_body, motion=walk, name="walk"),
        }
        for name, model in models.items():
            entry = registry.get(name)
            panel = entry.panel(model)
            assert isinstance(panel, Panel) and panel.title == entry.title
        assert registry.get("rating").layout_for(models["rating"]) == "side-by-side"
        assert registry.get("fit-debugger").layout_for(models["fit-debugger"]) == "single"  # no fit loaded
        assert registry.get("token-scrubber").layout_for(models["token-scrubber"]) == "side-by-side"


def test_an_unknown_screen_is_refused_with_the_known_names():
    with pytest.raises(KeyError, match="unknown screen 'nope' .*fit-debugger.*rating"):
        registry.get("nope")
    with pytest.raises(KeyError, match="unknown screen 'registry'"):
        registry.get("registry")
    with pytest.raises(KeyError, match="unknown screen '_fit-plots'"):
        registry.get("_fit-plots")
