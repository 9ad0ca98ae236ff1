"""The judge registry: a new judge is one file -- in the judges folder or in another
installed package (a ``motionscope.judges`` entry point) -- and `motionscope judge` runs it."""

from __future__ import annotations

import json
import sys
import textwrap

import pytest

from motionscope.cli import main
from motionscope.engine.rating import judges as judges_package
from motionscope.engine.rating.judges.base import JudgeError
from motionscope.engine.rating.judges.registry import JudgeEntry, available, get
from motionscope.engine.rating.store import Store
from rating_fixtures import small_spec

ONE_FILE_JUDGE = textwrap.dedent('''
    """A judge in one file: every motion gets the same physical label; the label is an option."""
    from motionscope.engine.rating.judges.base import Assessment, Judge
    from motionscope.engine.rating.judges.registry import JudgeEntry


    class SteadyJudge(Judge):
        name, version = "{name}", "1"

        def __init__(self, rubric, label):
            super().__init__(rubric)
            self.label = label

        def assess(self, motion, prompt, actions):
            assert motion.has_joints  # it asked for joints: the command provides them
            others = [d.key for d in self.rubric.dimensions if d.key != "physical"]
            scored = self.rubric.score({{"physical": self.label}}, len(actions) > 1, not_judged=others)
            return Assessment(self.name, self.version, self.rubric.identity, scored.labels, scored.score,
                              not_judged=tuple(others))


    JUDGE = JudgeEntry("{name}", "the same physical label for every motion",
                       lambda ctx: SteadyJudge(ctx.rubric, ctx.options.get("label", "good")),
                       needs=frozenset({{"joints"}}), options={{"label": "the physical label to give"}})
''')


@pytest.fixture()
def store_path(tmp_path):
    path = tmp_path / "s.db"
    with Store(path, create=True) as s:
        s.create_study(small_spec(n_items=2))
    return path


def test_the_shipped_judges_are_registered_with_what_they_need():
    judges = available()
    assert {"heuristic", "gemini", "import"} <= set(judges)
    assert judges["heuristic"].needs == {"joints"} and judges["gemini"].needs == {"video"}
    assert judges["import"].needs == {"file"} and "model" in judges["gemini"].options
    with pytest.raises(JudgeError, match="unknown judge 'oracle' \\(choose from .*heuristic"):
        get("oracle")
    with pytest.raises(ValueError, match="unknown needs"):
        JudgeEntry("x", "", lambda c: None, needs=frozenset({"gpu"}))


def test_a_judge_dropped_into_the_judges_folder_is_one_file(tmp_path, store_path, capsys, monkeypatch):
    folder = tmp_path / "more_judges"
    folder.mkdir()
    (folder / "steady.py").write_text(ONE_FILE_JUDGE.format(name="steady"))
    monkeypatch.setattr(judges_package, "__path__", list(judges_package.__path__) + [str(folder)])
    monkeypatch.delitem(sys.modules, "motionscope.engine.rating.judges.steady", raising=False)
    assert main(["judge", str(store_path), "--judge", "steady", "--set", "label=minor_issues", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["assessed"] == 6  # 2 items x 3 methods
    with Store(store_path) as s:
        got = s.assessments(s.study().id, "steady")
    assert len(got) == 6 and {a["labels"]["physical"] for a in got} == {"minor_issues"}
    assert main(["judge", str(store_path), "--judge", "steady", "--set", "colour=red"]) == 2
    assert "no option colour (its options: label)" in capsys.readouterr().err
    assert main(["judge", str(store_path), "--judge", "list"]) == 0
    assert "steady: the same physical label" in capsys.readouterr().out


def test_a_judge_from_another_package_via_an_entry_point(tmp_path, store_path, capsys, monkeypatch):
    site = tmp_path / "site"
    site.mkdir()
    (site / "their_judge.py").write_text(ONE_FILE_JUDGE.format(name="theirs"))
    info = site / "their_judge-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: their-judge\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[motionscope.judges]\ntheirs = their_judge:JUDGE\n")
    monkeypatch.syspath_prepend(str(site))
    assert main(["judge", str(store_path), "--judge", "theirs", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["judges"] == ["theirs"]
    assert main(["judge", str(store_path), "--judge", "theirs", "extra.jsonl"]) == 2
    assert "takes no file" in capsys.readouterr().err
