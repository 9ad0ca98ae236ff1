"""The demo study from the procedural library: real differences for raters and judges to find."""

from __future__ import annotations

import json

import pytest

from motionscope.assets_procedural.demo_study import demo_study
from motionscope.cli import main
from motionscope.engine.rating.judges.heuristic import HeuristicJudge
from motionscope.engine.rating.store import Store


@pytest.fixture(scope="module")
def spec(default_body):
    return demo_study(num_prompts=2, body=default_body)


def test_demo_items_and_degradations(spec):
    walk, cartwheel_slash = [it for it in spec.items if not it.is_gold]
    assert walk.actions == ("walk",) and walk.category == "single" and walk.family == "locomotion"
    assert cartwheel_slash.actions == ("cartwheel", "slash") and cartwheel_slash.category == "multi"
    assert any(word in walk.prompt.lower() for word in ("walk", "step"))
    expected = {"clean", "jitter", "foot_sliding", "abrupt_cut", "wrong_action"}
    assert expected <= set(walk.motions) and set(walk.motions) <= expected | {"tokenizer"}
    clean = walk.motions["clean"]
    assert walk.motions["wrong_action"].meta["shown_actions"] != ["walk"]
    assert walk.motions["abrupt_cut"].num_frames < clean.num_frames
    for name, m in walk.motions.items():
        assert m.fps == 30 and m.has_params, name
    again = demo_study(num_prompts=2, body=None)
    assert again.items[0].prompt == walk.prompt  # same seed, same study


def test_heuristic_judge_separates_the_defects(spec, default_body):
    judge = HeuristicJudge(body_model=default_body)
    scores = {}
    for item in spec.items:
        for method, motion in item.motions.items():
            scores[(item.key, method)] = judge.assess(motion, item.prompt, item.actions)
    walk = spec.items[0].key
    assert scores[(walk, "clean")].score == 10
    for defect in ("jitter", "foot_sliding", "abrupt_cut"):
        assert scores[(walk, defect)].score < scores[(walk, "clean")].score, defect
    multi = spec.items[1].key
    assert scores[(multi, "abrupt_cut")].labels["transition"] == "abrupt"
    # the gold items' known physical labels are what the physics measures too
    for item in (it for it in spec.items if it.is_gold):
        for method, known in item.gold.items():
            if "physical" in known:
                assert scores[(item.key, method)].labels["physical"] == known["physical"], (item.key, method)
    assert scores[(multi, "clean")].labels["transition"] == "seamless"
    assert scores[(walk, "foot_sliding")].details["measures"]["foot_skating"]["ratio"] > 0.3


def test_study_create_demo_cli(tmp_path, capsys):
    store = tmp_path / "demo.db"
    code = main(["study", "create", str(store), "--demo", "--prompts", "2", "--raters", "ann,bob", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["items"] == 6 and out["raters"] == ["ann", "bob"] and out["sequences"] >= 18
    assert out["design"] == {"gold_items": 4, "core_items": 0, "repeats": 2, "repeat_gap": 3}
    with Store(store) as s:
        study = s.study("demo")
        # 5-6 motions per prompt: 3 trials each, 4 gold trials, 2 repeats
        assert len(s.assignments(study.id, "ann")) == 2 * 3 + 4 + 2
        assert "jitter" in study.description
        design = s.study_design(study.id)
        assert len(design.gold_items) == 4 and len(design.gold) == 8 and len(design.repeat_of) == 4


def test_demo_gold_items_are_a_clean_clip_against_a_known_defect(spec, default_body):
    gold = [it for it in spec.items if it.is_gold]
    assert [next(m for m in it.motions if m != "clean") for it in gold] == [
        "foot_sliding",
        "jitter",
        "penetration",
        "missing_action",
    ]
    for it in gold:
        assert set(it.gold) == set(it.motions) and it.gold["clean"] == {"correct": "all_correct", "physical": "good"}
    missing = gold[3]
    assert missing.actions == ("walk", "wave") and missing.gold["missing_action"] == {"correct": "partially_correct"}
    cut, clean = missing.motions["missing_action"], missing.motions["clean"]
    assert cut.num_frames == clean.meta["segments"][1][0] and cut.meta["shown_actions"] == ["walk"]
    sunk = gold[2].motions["penetration"]
    assert float(gold[2].motions["clean"].transl[:, 1].mean() - sunk.transl[:, 1].mean()) == pytest.approx(
        0.15, abs=1e-5
    )


def test_tokenizer_reconstruction_when_a_checkpoint_is_given(tmp_path, default_body):
    """An untrained tiny tokenizer: the 'tokenizer' version is its encode/decode round trip."""
    import numpy as np
    import torch

    from motionscope.engine.tokenizer.autoencoder import FSQAE, PRESETS
    from motionscope.engine.tokenizer.checkpoint import save_checkpoint
    from motionscope.engine.tokenizer.representation import Normalizer

    torch.manual_seed(0)
    model = FSQAE(PRESETS["tiny"])
    normalizer = Normalizer(np.zeros(85, np.float32), np.ones(85, np.float32))
    path = tmp_path / "tiny.pt"
    save_checkpoint(path, model, normalizer, fps=30.0, preset="tiny")
    spec = demo_study(num_prompts=1, body=default_body, tokenizer_checkpoint=path, num_gold=0)
    (item,) = spec.items
    rec = item.motions["tokenizer"]
    clean = item.motions["clean"]
    assert rec.has_params and rec.meta["degradation"] == "tokenizer" and rec.meta["prompt"] == clean.meta["prompt"]
    assert abs(rec.num_frames - clean.num_frames) <= 1
    assert not np.allclose(rec.body_pose[:10], clean.body_pose[:10], atol=1e-3)  # it did change
    with pytest.raises(FileNotFoundError, match="missing.pt"):
        demo_study(num_prompts=1, body=default_body, tokenizer_checkpoint=tmp_path / "missing.pt")
