"""Fuzzing the readers: mutated BVH and npz files must give a Motion or our own error types,
never a raw numpy / zipfile / unicode traceback.

Runs derandomised (the same examples every run) so CI is stable; set
``MOTIONSCOPE_FUZZ_EXAMPLES=5000 MOTIONSCOPE_FUZZ_RANDOM=1`` for a longer, random hunt. Every
failure found is kept below as an explicit regression test.
"""

from __future__ import annotations

import io
import os
import re
import tempfile

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from motionscope.engine.io import MotionFormatError, load_motion
from motionscope.engine.motion import Motion, MotionError

from test_io_bvh import small_bvh_text

# A numpy warning (overflow in a cast, invalid value) means a reader let bad values through.
pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")

EXAMPLES = int(os.environ.get("MOTIONSCOPE_FUZZ_EXAMPLES", "150"))
FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,
    database=None,
    derandomize=not os.environ.get("MOTIONSCOPE_FUZZ_RANDOM"),
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

VALID_BVH = small_bvh_text(seed=1, frames=4).encode()


def _npz_bytes(**arrays) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


_R, _T = np.random.default_rng(0), 3
VALID_NPZ = {
    "params": _npz_bytes(
        global_orient=_R.normal(size=(_T, 3)),
        transl=_R.normal(size=(_T, 3)),
        body_pose=_R.normal(size=(_T, 63)),
        betas=_R.normal(size=10),
        fps=np.float64(30),
        meta_json=np.asarray('{"prompt": "walk"}'),
    ),
    "amass": _npz_bytes(
        poses=_R.normal(size=(_T, 156)),
        trans=_R.normal(size=(_T, 3)),
        betas=_R.normal(size=16),
        mocap_framerate=np.float64(120),
    ),
    "joints": _npz_bytes(joints=_R.normal(size=(_T, 22, 3)), joint_ids=np.arange(22), fps=np.float64(20)),
}


def load_bytes(raw: bytes, suffix: str, **kwargs) -> Motion | None:
    """Write ``raw`` to a temporary file and load it; return the Motion or None on our errors."""
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "fuzz" + suffix)
        with open(path, "wb") as handle:
            handle.write(raw)
        try:
            motion = load_motion(path, **kwargs)
        except MotionError as err:  # MotionFormatError included
            msg = str(err)
            assert msg.startswith(path + ": "), msg
            assert "\n" not in msg, msg
            return None
    assert motion.num_frames > 0 and np.isfinite(motion.fps) and motion.fps > 0
    if motion.joints is not None:
        assert not np.isinf(motion.joints).any()
    return motion


# ---------------------------------------------------------------------------- mutations
def truncations(raw: bytes):
    return st.integers(0, len(raw)).map(lambda n: raw[:n])


def byte_flips(raw: bytes):
    flips = st.lists(st.tuples(st.integers(0, len(raw) - 1), st.integers(0, 255)), min_size=1, max_size=6)

    def apply(changes):
        b = bytearray(raw)
        for pos, value in changes:
            b[pos] = value
        return bytes(b)

    return flips.map(apply)


_NUMBER = re.compile(rb"-?\d+(\.\d*)?(e-?\d+)?|-?\.\d+")
BAD_NUMBERS = st.sampled_from(
    [
        b"nan",
        b"inf",
        b"-inf",
        b"1e999",
        b"1e308",
        b"-",
        b".",
        b"abc",
        b"",
        b"1.2.3",
        b"0x10",
        b"1e",
        b"--1",
        b"\xff",
        b"1 2",
        b"\n",
        b"{",
        b"}",
        b"0",
        b"-0",
    ]
)


def number_corruptions(raw: bytes):
    spans = [m.span() for m in _NUMBER.finditer(raw)]

    def apply(changes):
        out = raw
        # From the last span backwards, so the earlier spans stay valid.
        for index, replacement in sorted(set(changes), key=lambda c: -spans[c[0]][0]):
            start, end = spans[index]
            out = out[:start] + replacement + out[end:]
        return out

    return st.lists(
        st.tuples(st.integers(0, len(spans) - 1), BAD_NUMBERS | st.binary(max_size=4)),
        min_size=1,
        max_size=3,
        unique_by=lambda c: c[0],
    ).map(apply)


def line_edits(raw: bytes):
    lines = raw.split(b"\n")

    def apply(args):
        index, action = args
        i = index % len(lines)
        if action == 0:
            new = lines[:i] + lines[i + 1 :]
        elif action == 1:
            new = lines[:i] + [lines[i]] + lines[i:]
        else:
            new = lines[:i] + [lines[i][: len(lines[i]) // 2]] + lines[i + 1 :]
        return b"\n".join(new)

    return st.tuples(st.integers(0, len(lines) - 1), st.integers(0, 2)).map(apply)


def bvh_mutations():
    return truncations(VALID_BVH) | byte_flips(VALID_BVH) | number_corruptions(VALID_BVH) | line_edits(VALID_BVH)


@FUZZ
@given(raw=bvh_mutations())
def test_fuzz_bvh_mutations(raw):
    load_bytes(raw, ".bvh")


@FUZZ
@given(raw=bvh_mutations())
def test_fuzz_bvh_mutations_unknown_extension(raw):
    load_bytes(raw, ".txt")


@FUZZ
@given(kind=st.sampled_from(sorted(VALID_NPZ)), data=st.data())
def test_fuzz_npz_bytes(kind, data):
    raw = VALID_NPZ[kind]
    mutated = data.draw(truncations(raw) | byte_flips(raw))
    load_bytes(mutated, ".npz")


# Structured fuzzing: right keys, arbitrary shapes and dtypes.
DTYPES = st.sampled_from([np.float32, np.float64, np.int64, np.uint8, np.bool_, np.complex64, "U3", "S2"])
SHAPES = st.lists(st.integers(0, 5), min_size=0, max_size=4).map(tuple) | st.sampled_from(
    [
        (),
        (1,),
        (10,),
        (3, 3),
        (3, 63),
        (3, 21, 3),
        (3, 45),
        (3, 22, 3),
        (3, 28, 3),
        (3, 55, 3),
        (3, 156),
        (3, 165),
        (3, 85),
        (22,),
        (0, 3),
        (0, 22, 3),
    ]
)
KEYS = st.sampled_from(
    [
        "global_orient",
        "transl",
        "body_pose",
        "betas",
        "left_hand_pose",
        "jaw_pose",
        "fps",
        "mocap_framerate",
        "joints",
        "joint_ids",
        "meta_json",
        "poses",
        "trans",
        "smplx85",
        "gender",
        "other",
    ]
)


@st.composite
def random_arrays(draw):
    keys = draw(st.lists(KEYS, min_size=1, max_size=6, unique=True))
    out = {}
    for key in keys:
        dtype, shape = draw(DTYPES), draw(SHAPES)
        fill = draw(st.sampled_from([0.0, 1.0, -1.0, np.nan, np.inf, 30.0, 1e300]))
        if np.dtype(dtype).kind in "US":
            out[key] = np.full(shape, "ab", dtype=dtype)
        else:
            with np.errstate(invalid="ignore", over="ignore"):
                out[key] = (
                    np.full(shape, fill).astype(dtype)
                    if np.dtype(dtype).kind in "fc"
                    else np.full(shape, 0 if not np.isfinite(fill) else min(fill, 200)).astype(dtype)
                )
    return out


@FUZZ
@given(arrays=random_arrays(), fps=st.sampled_from([None, 30.0]))
def test_fuzz_npz_structure(arrays, fps):
    load_bytes(_npz_bytes(**arrays), ".npz", fps=fps)


@FUZZ
@given(shape=SHAPES, dtype=DTYPES, fps=st.sampled_from([None, 25.0]))
def test_fuzz_npy_structure(shape, dtype, fps):
    buf = io.BytesIO()
    np.save(buf, np.ones(shape, dtype=dtype))
    load_bytes(buf.getvalue(), ".npy", fps=fps)


@FUZZ
@given(raw=st.binary(max_size=200), suffix=st.sampled_from([".bvh", ".npz", ".npy", ""]))
def test_fuzz_random_bytes(raw, suffix):
    load_bytes(raw, suffix)
    load_bytes(b"PK\x03\x04" + raw, suffix)
    load_bytes(b"\x93NUMPY" + raw, suffix)
    load_bytes(b"HIERARCHY\n" + raw, suffix)


# ---------------------------------------------------------------------------- regressions
# Cases the fuzzers found; each failed (raised a foreign exception) before its fix.
def _expect_our_error(raw: bytes, suffix: str, fragment: str, **kwargs):
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "case" + suffix)
        with open(path, "wb") as handle:
            handle.write(raw)
        with pytest.raises(MotionFormatError) as info:
            load_motion(path, **kwargs)
    assert fragment in str(info.value), str(info.value)


def test_regression_bvh_position_beyond_float32_range():
    """Found by test_fuzz_bvh_mutations: a root position of 1e39 is finite in float64 but
    overflowed the float32 joints with a RuntimeWarning."""
    lines = VALID_BVH.split(b"\n")
    data_at = next(i for i, line in enumerate(lines) if line.startswith(b"Frame Time")) + 1
    values = lines[data_at].split()
    values[0] = b"1e39"
    lines[data_at] = b" ".join(values)
    _expect_our_error(b"\n".join(lines), ".bvh", "BVH values too large: a joint lies 5.64e+37 m from the origin")


@pytest.mark.parametrize("key, shape", [("joints", (2, 22, 3)), ("body_pose", (2, 63))])
def test_regression_npz_values_beyond_float32_range(key, shape):
    """Found reviewing the float32 cast after the BVH case above (the structured fuzzer seldom
    draws a valid shape, float64 and 1e300 together): 1e300 is finite in float64, the float32
    Motion arrays overflowed to inf with a RuntimeWarning."""
    arrays = {key: np.full(shape, 1e300), "fps": np.float64(30)}
    if key == "body_pose":
        arrays["global_orient"] = np.zeros((2, 3))
    _expect_our_error(_npz_bytes(**arrays), ".npz", f"'{key}' holds a value of 1e+300")
