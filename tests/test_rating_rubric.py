"""The rubric file format, validation messages, and the paper's worked cases (appendix B)."""

import json

import pytest

from motionscope.engine.rating.rubric import Rubric, RubricError


@pytest.fixture(scope="module")
def paper():
    return Rubric.default()


def test_paper_case_1_high_quality_scores_10(paper):
    s = paper.score(
        {"correct": "all_correct", "order": "yes", "transition": "seamless", "physical": "good"}, multi_action=True
    )
    assert s.score == 10
    assert s.points == {"correct": 4, "order": 2, "transition": 2, "physical": 2}


def test_paper_case_2_low_quality_scores_5(paper):
    s = paper.score(
        {"correct": "partially_correct", "order": "yes", "transition": "abrupt", "physical": "minor_issues"},
        multi_action=True,
    )
    assert s.score == 5
    assert s.points == {"correct": 2, "order": 2, "transition": 0, "physical": 1}


def test_paper_levels_from_design_notes(paper):
    assert {lab.key: lab.points for lab in paper.dimension("physical").labels} == {
        "good": 2,
        "minor_issues": 1,
        "major_issues": 0,
    }
    assert paper.dimension("correct").max_points == 4
    assert [d.key for d in paper.applicable(False)] == ["correct", "physical"]


@pytest.mark.parametrize(
    "labels, expected",
    [
        ({"correct": "all_correct", "physical": "good"}, 10.0),
        ({"correct": "partially_correct", "physical": "minor_issues"}, 5.0),
        ({"correct": "all_correct", "physical": "major_issues"}, 10 * 4 / 6),
        ({"correct": "incorrect", "physical": "major_issues"}, 0.0),
    ],
)
def test_single_action_rescaled_over_applicable_dimensions(paper, labels, expected):
    s = paper.score(labels, multi_action=False)
    assert s.score == pytest.approx(expected)
    assert s.skipped == {"order": "not_applicable", "transition": "not_applicable"}
    assert 0 <= s.score <= 10


def test_single_action_accepts_not_applicable_and_ignores_given_order(paper):
    a = paper.score(
        {"correct": "all_correct", "order": "not_applicable", "transition": None, "physical": "good"},
        multi_action=False,
    )
    b = paper.score(
        {"correct": "all_correct", "order": "no", "transition": "abrupt", "physical": "good"}, multi_action=False
    )
    assert a.score == b.score == 10


def test_unknown_label_is_named_with_the_allowed_ones(paper):
    with pytest.raises(
        RubricError, match=r"dimension 'physical': unknown label 'great' \(allowed: good, minor_issues, major_issues\)"
    ):
        paper.score({"correct": "all_correct", "order": "yes", "transition": "seamless", "physical": "great"}, True)


def test_missing_dimension_is_named(paper):
    with pytest.raises(RubricError, match="dimension 'transition' is missing"):
        paper.score({"correct": "all_correct", "order": "yes", "physical": "good"}, multi_action=True)
    with pytest.raises(RubricError, match="dimension 'order' is 'not_applicable' but it applies"):
        paper.score(
            {"correct": "all_correct", "order": "not_applicable", "transition": "seamless", "physical": "good"},
            multi_action=True,
        )


def test_unknown_dimension_is_named(paper):
    with pytest.raises(RubricError, match="unknown dimension 'style'"):
        paper.score({"correct": "all_correct", "physical": "good", "style": "nice"}, multi_action=False)


def test_not_judged_dimensions_rescale_like_single_action(paper):
    s = paper.score({"transition": "abrupt", "physical": "good"}, True, not_judged=("correct", "order"))
    assert s.score == pytest.approx(5.0)
    assert s.skipped == {"correct": "not_judged", "order": "not_judged"}


def test_round_trip_and_custom_rubric_file(tmp_path, paper):
    path = tmp_path / "r.json"
    path.write_text(paper.to_json())
    assert Rubric.load(path) == paper
    custom = {
        "name": "tiny",
        "version": "3",
        "max_score": 5,
        "dimensions": [{"key": "ok", "labels": [{"key": "y", "points": 1}, {"key": "n", "points": 0}]}],
    }
    path.write_text(json.dumps(custom))
    r = Rubric.load(path)
    assert r.identity == "tiny@3" and r.score({"ok": "y"}, False).score == 5


@pytest.mark.parametrize(
    "broken, message",
    [
        ("{", "not valid JSON"),
        ('{"name": "x", "version": "1"}', "missing 'dimensions'"),
        (
            '{"name": "x", "version": "1", "dimensions": [{"key": "a", "labels": [{"key": "y", "points": 1}]}]}',
            "dimension 'a': 'labels' must list at least two",
        ),
        (
            '{"name": "x", "version": "1", "dimensions": [{"key": "a", "applies_to": "some", "labels": []}]}',
            "'applies_to' must be one of",
        ),
    ],
)
def test_broken_rubric_file_names_file_and_problem(tmp_path, broken, message):
    path = tmp_path / "bad.json"
    path.write_text(broken)
    with pytest.raises(RubricError, match=message) as info:
        Rubric.load(path)
    assert str(path) in str(info.value)
