"""The action catalogue: name -> category, synthesiser, and prompt phrasings.

Categories follow the paper's families (appendix C.1): locomotion, manipulation, gesture,
full-body. Prompt templates use the words an action's synthesiser reports (``builder.words``:
pace, path, side, count...), so a prompt says what the clip actually does.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from motionscope.assets_procedural.motions import cartwheel, full_body, gestures, locomotion

CATEGORIES = ("locomotion", "manipulation", "gesture", "full-body")


@dataclass(frozen=True)
class Action:
    name: str
    category: str
    synthesise: Callable
    phrases: tuple[str, ...]  # format templates over the synthesiser's words
    gerunds: tuple[str, ...]  # short forms for compositions ("walking forward")


def _count(n: int) -> str:
    return {
        1: "once",
        2: "twice",
        3: "three times",
        4: "four times",
        5: "five times",
        6: "six times",
        7: "seven times",
    }.get(int(n), f"{n} times")


def _words(action: str, w: dict) -> dict:
    """Derived phrases for the templates (side names, counts in words...)."""
    out = dict(w)
    if "count" in w:
        out["times"] = _count(w["count"])
    if "side" in w:
        out["hand"] = "both hands" if w["side"] == "both" else f"the {w['side']} hand"
        out["leg"] = f"the {w['side']} leg"
    if action == "pick_up":
        out["hand"] = "both hands" if w["hand"] == "both" else f"the {w['hand']} hand"
        out["how"] = "squats down" if w["squat"] else "bends over"
    if action == "slash":
        out["grip"] = f"with the {w['hand']} hand"
    if action == "jump":
        out["where"] = "forward" if w["forward"] else "straight up"
        out["how"] = "high" if w["high"] else ""
    if action == "kick":
        out["how"] = "high" if w["high"] else ""
    if action == "wave":
        out["how"] = "high above the head" if w["high"] else ""
    if action == "squat":
        out["how"] = "deep" if w["deep"] else ""
        out["arms"] = {
            "forward": "with the arms stretched forward",
            "hips": "with hands on the hips",
            "chest": "with hands held at the chest",
        }[w["arms"]]
    return out


ACTIONS: dict[str, Action] = {
    a.name: a
    for a in (
        Action(
            "walk",
            "locomotion",
            locomotion.walk,
            (
                "a person walks {pace} {path}",
                "someone walks {path} {pace}",
                "a person takes {steps} steps {path}",
                "walking {pace} {path}",
                "a man walks {path}",
                "the person walks {path} and stops",
            ),
            ("walks {path}", "takes a few steps {path}"),
        ),
        Action(
            "run",
            "locomotion",
            locomotion.run,
            (
                "a person runs {pace} {path}",
                "someone jogs {path}",
                "a person runs {path}",
                "running {path} {pace}",
                "the person runs {path} and comes to a stop",
            ),
            ("runs {path}", "jogs {path}"),
        ),
        Action(
            "turn",
            "locomotion",
            locomotion.turn,
            (
                "a person turns around to the {direction}",
                "someone turns {degrees} degrees to the {direction} on the spot",
                "the person turns in place to the {direction}",
                "turning around in place",
            ),
            ("turns to the {direction}", "turns around"),
        ),
        Action(
            "jump",
            "full-body",
            full_body.jump,
            (
                "a person jumps {how} {where}",
                "someone does a {how} jump {where}",
                "the person jumps {where} and lands",
                "jumping {where}",
            ),
            ("jumps {where}", "jumps"),
        ),
        Action(
            "squat",
            "full-body",
            full_body.squat,
            (
                "a person does {how} squats {arms}",
                "someone squats down {times} {arms}",
                "the person squats {times}",
                "squatting {times}",
            ),
            ("squats {times}", "does a squat"),
        ),
        Action(
            "kick",
            "full-body",
            full_body.kick,
            (
                "a person kicks {how} with {leg}",
                "someone does a front kick with {leg} {times}",
                "the person kicks forward {times}",
                "kicking forward with {leg}",
            ),
            ("kicks with {leg}", "kicks forward"),
        ),
        Action(
            "sit_stand",
            "full-body",
            full_body.sit_stand,
            (
                "a person sits down and stands back up",
                "someone sits on a chair and then gets up",
                "the person sits down for a moment, then stands",
                "sitting down and standing up again",
            ),
            ("sits down and stands up", "sits down, then gets up"),
        ),
        Action(
            "pick_up",
            "manipulation",
            full_body.pick_up,
            (
                "a person {how} and picks something up from the floor with {hand}",
                "someone picks up an object from the ground",
                "the person bends down to pick something up",
                "picking up an object from the floor with {hand}",
            ),
            ("picks something up from the floor", "picks up an object"),
        ),
        Action(
            "cartwheel",
            "full-body",
            cartwheel.cartwheel,
            (
                "a person does a cartwheel to the {direction}",
                "someone performs a cartwheel",
                "the person cartwheels to the {direction}",
                "doing a cartwheel",
            ),
            ("does a cartwheel", "cartwheels to the {direction}"),
        ),
        Action(
            "slash",
            "manipulation",
            gestures.slash,
            (
                "a person performs a sword dance, slashing {grip}",
                "someone swings an imaginary sword {times}",
                "the person slashes with a sword {grip}",
                "sword dancing with slashing cuts",
            ),
            ("does a sword dance", "slashes with a sword"),
        ),
        Action(
            "wave",
            "gesture",
            gestures.wave,
            (
                "a person waves {hand} {how}",
                "someone raises {hand} and waves",
                "the person waves hello",
                "waving {hand}",
            ),
            ("waves {hand}", "waves"),
        ),
        Action(
            "punch",
            "gesture",
            gestures.punch,
            (
                "a person throws punches",
                "someone boxes, punching {times}",
                "the person punches forward {times}",
                "throwing jabs and crosses",
            ),
            ("throws a few punches", "punches"),
        ),
    )
}

ACTION_NAMES: tuple[str, ...] = tuple(ACTIONS)
_CONNECTORS = (
    "{a}, then {b}",
    "{a} and then {b}",
    "first {a}, then {b}",
    "{a}, after that {b}",
    "{a}, followed by {b}",
)


def _fill(template: str, words: dict) -> str:
    class Blank(dict):
        def __missing__(self, key):
            return ""

    text = template.format_map(Blank(words))
    return " ".join(text.split())


def single_prompt(action: str, words: dict, rng: np.random.Generator) -> str:
    a = ACTIONS[action]
    return _fill(str(rng.choice(a.phrases)), _words(action, words))


def composition_prompt(actions: list[str], words: list[dict], rng: np.random.Generator) -> str:
    """ "a person walks forward, then does a cartwheel" (varied connectors)."""
    parts = [_fill(str(rng.choice(ACTIONS[a].gerunds)), _words(a, w)) for a, w in zip(actions, words, strict=True)]
    subject = str(rng.choice(["a person", "someone", "the person", "a man", "a woman"]))
    text = parts[0]
    for nxt in parts[1:]:
        text = str(rng.choice(_CONNECTORS)).format(a=text, b=nxt)
    return f"{subject} {text}"
