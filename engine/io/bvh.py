"""BVH (Biovision hierarchy) files: a reader for any hierarchy and forward kinematics.

``read_bvh(path)`` parses the file's own hierarchy (joint names, parents, offsets, the
channels each joint declares, in the declared order) and its MOTION section. ``world_positions``
runs forward kinematics, vectorised over frames, to world joint positions in metres.

Conventions (those of the format and of Blender's importer):

- A joint's local rotation is the product of its rotation channels in the order the file
  lists them, e.g. ``Zrotation Yrotation Xrotation`` -> R = Rz @ Ry @ Rx, angles in degrees,
  acting on column vectors.
- A joint's local translation is its OFFSET, with each position channel (``Xposition``...)
  replacing that component (the CMU root has OFFSET 0 and three position channels).
- world_R[j] = world_R[parent] @ R_local[j];
  world_p[j] = world_p[parent] + world_R[parent] @ t_local[j].
- Lengths are multiplied by ``scale``: the default ``CMU_SCALE`` = 0.056444 turns the CMU
  conversion's units into metres (1 unit = 1/0.45 inch = 0.056444 m). For a BVH in
  centimetres pass 0.01.

The axes are kept as the file has them (the CMU files are Y-up, see ``cmu.py``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from motionscope.engine.io.errors import MotionFormatError
from motionscope.engine.io.formats import CMU_SCALE

#: Joint positions beyond this distance from the origin (metres) are refused as corrupt.
MAX_REACH_M = 1e7

_ROTATION_CHANNELS = {"Xrotation": 0, "Yrotation": 1, "Zrotation": 2}
_POSITION_CHANNELS = {"Xposition": 0, "Yposition": 1, "Zposition": 2}
_ALL_CHANNELS = set(_ROTATION_CHANNELS) | set(_POSITION_CHANNELS)


@dataclass
class BVHData:
    """What a BVH file holds. J joints (End Sites not counted), C channels, T frames.

    names:      (J,) joint names as written in the file, in hierarchy (depth-first) order.
    parents:    (J,) int64 parent index, -1 for the root; parents precede children.
    offsets:    (J, 3) OFFSET of each joint, file units.
    channels:   per joint, the channel names in declared order.
    end_sites:  (parent index, (3,) offset) of every End Site, file units.
    frame_time: seconds per frame.
    values:     (T, C) float64 channel values, columns in declaration order.
    """

    names: list[str]
    parents: np.ndarray
    offsets: np.ndarray
    channels: list[tuple[str, ...]]
    end_sites: list[tuple[int, np.ndarray]] = field(default_factory=list)
    frame_time: float = 1 / 30
    values: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))

    @property
    def num_frames(self) -> int:
        return int(self.values.shape[0])

    @property
    def fps(self) -> float:
        """1 / frame_time, rounded to an integer when the file's rounding of the frame time
        is all that separates them (0.0083333 s -> 120 fps)."""
        fps = 1.0 / self.frame_time
        return float(round(fps)) if abs(fps - round(fps)) <= 1e-4 * fps else fps

    def channel_columns(self) -> list[np.ndarray]:
        """Per joint, the column indices of its channels in ``values``."""
        out, start = [], 0
        for ch in self.channels:
            out.append(np.arange(start, start + len(ch)))
            start += len(ch)
        return out


# ---------------------------------------------------------------------------- parsing
def _decode(path: str, raw: bytes) -> str:
    if b"\x00" in raw:
        raise MotionFormatError(path, "not a BVH text file (contains NUL bytes)")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise MotionFormatError(path, f"not a BVH text file (not UTF-8/ASCII at byte {err.start})") from None


def _number(path: str, token: str, what: str) -> float:
    try:
        value = float(token)
    except ValueError:
        raise MotionFormatError(path, f"non-numeric {what}: {token!r}") from None
    if not np.isfinite(value):
        raise MotionFormatError(path, f"{what} is not finite: {token!r}")
    return value


def _parse_hierarchy(path: str, text: str) -> tuple[list, list, list, list, list]:
    tokens = text.split()
    if not tokens or tokens[0] != "HIERARCHY":
        raise MotionFormatError(path, "not a BVH file (does not start with HIERARCHY)")
    names: list[str] = []
    parents: list[int] = []
    offsets: list[np.ndarray | None] = []
    channels: list[tuple[str, ...]] = []
    end_sites: list[tuple[int, np.ndarray]] = []
    # Stack of open blocks: joint index, or ("end", parent index, [offset]) for End Site.
    stack: list = []
    i, n = 1, len(tokens)
    done = False

    def need(count: int, what: str) -> list[str]:
        if i + count > n:
            raise MotionFormatError(path, f"truncated BVH: hierarchy ends inside {what}")
        return tokens[i : i + count]

    def top_joint(what: str) -> int:
        if not stack or isinstance(stack[-1], tuple):
            raise MotionFormatError(path, f"{what} outside a joint block")
        return stack[-1]

    while i < n and not done:
        tok = tokens[i]
        if tok in ("ROOT", "JOINT"):
            name, brace = need(3, f"{tok} header")[1:]
            if tok == "ROOT" and (stack or names):
                raise MotionFormatError(path, "more than one ROOT (only single-skeleton BVH files are read)")
            if tok == "JOINT":
                top_joint(f"JOINT {name}")
            if brace != "{":
                raise MotionFormatError(path, f"expected '{{' after {tok} {name}, got {brace!r}")
            parents.append(stack[-1] if stack else -1)
            names.append(name)
            offsets.append(None)
            channels.append(())
            stack.append(len(names) - 1)
            i += 3
        elif tok == "End":
            site, brace = need(3, "End Site header")[1:]
            if site != "Site" or brace != "{":
                raise MotionFormatError(path, f"expected 'End Site {{', got 'End {site} {brace}'")
            stack.append(("end", top_joint("End Site"), []))
            i += 3
        elif tok == "OFFSET":
            values = need(4, "OFFSET")[1:]
            offset = np.array([_number(path, v, "OFFSET value") for v in values])
            if not stack:
                raise MotionFormatError(path, "OFFSET outside a joint block")
            if isinstance(stack[-1], tuple):
                stack[-1][2].append(offset)
            else:
                if offsets[stack[-1]] is not None:
                    raise MotionFormatError(path, f"joint {names[stack[-1]]} has two OFFSETs")
                offsets[stack[-1]] = offset
            i += 4
        elif tok == "CHANNELS":
            joint = top_joint("CHANNELS")
            count_tok = need(2, "CHANNELS")[1]
            try:
                count = int(count_tok)
            except ValueError:
                raise MotionFormatError(
                    path, f"joint {names[joint]}: non-numeric channel count {count_tok!r}"
                ) from None
            if not 0 <= count <= 6:
                raise MotionFormatError(path, f"joint {names[joint]}: channel count must be 0..6, got {count}")
            chans = tuple(need(2 + count, "CHANNELS")[2:])
            bad = [c for c in chans if c not in _ALL_CHANNELS]
            if bad:
                raise MotionFormatError(path, f"joint {names[joint]}: unknown channel {bad[0]!r}")
            if len(set(chans)) != len(chans):
                raise MotionFormatError(path, f"joint {names[joint]}: repeated channel in {' '.join(chans)}")
            if channels[joint]:
                raise MotionFormatError(path, f"joint {names[joint]} has two CHANNELS lines")
            channels[joint] = chans
            i += 2 + count
        elif tok == "}":
            if not stack:
                raise MotionFormatError(path, "unbalanced '}' in hierarchy")
            block = stack.pop()
            if isinstance(block, tuple):
                if len(block[2]) != 1:
                    raise MotionFormatError(path, f"End Site under {names[block[1]]} needs one OFFSET")
                end_sites.append((block[1], block[2][0]))
            elif offsets[block] is None:
                raise MotionFormatError(path, f"joint {names[block]} has no OFFSET")
            done = not stack
            i += 1
        else:
            raise MotionFormatError(path, f"unexpected token {tok!r} in hierarchy")
    if not names:
        raise MotionFormatError(path, "BVH hierarchy has no ROOT joint")
    if stack:
        raise MotionFormatError(
            path,
            f"truncated BVH: hierarchy ends inside joint "
            f"{names[stack[-1]] if not isinstance(stack[-1], tuple) else 'End Site'}",
        )
    if i < n:
        raise MotionFormatError(path, f"unexpected {tokens[i]!r} after the hierarchy (expected MOTION)")
    return names, parents, offsets, channels, end_sites


_HEADER_FRAMES = re.compile(r"^\s*Frames:\s*(\S*)\s*$")
_HEADER_TIME = re.compile(r"^\s*Frame\s+Time:\s*(\S*)\s*$")


def _parse_motion(path: str, lines: list[str], first_line: int, num_channels: int) -> tuple[float, np.ndarray]:
    """lines: the text after the MOTION keyword, split into lines; first_line: the file line
    number of lines[0] (for messages)."""
    rows = [(first_line + k, line) for k, line in enumerate(lines) if line.strip()]
    if len(rows) < 2:
        raise MotionFormatError(path, "truncated BVH: MOTION section lacks 'Frames:' and 'Frame Time:'")
    m = _HEADER_FRAMES.match(rows[0][1])
    if not m:
        raise MotionFormatError(path, f"line {rows[0][0]}: expected 'Frames: N', got {rows[0][1].strip()[:60]!r}")
    try:
        expected = int(m.group(1))
    except ValueError:
        raise MotionFormatError(path, f"non-numeric frame count {m.group(1)!r}") from None
    if expected <= 0:
        raise MotionFormatError(path, f"BVH has {expected} frames (needs at least one)")
    m = _HEADER_TIME.match(rows[1][1])
    if not m:
        raise MotionFormatError(
            path, f"line {rows[1][0]}: expected 'Frame Time: seconds', got {rows[1][1].strip()[:60]!r}"
        )
    frame_time = _number(path, m.group(1), "Frame Time")
    if frame_time <= 0:
        raise MotionFormatError(path, f"Frame Time must be positive, got {frame_time}")
    data = rows[2:]
    split = [line.split() for _, line in data]
    for k, (tokens, (lineno, _)) in enumerate(zip(split, data, strict=False)):
        if len(tokens) != num_channels:
            if k == len(data) - 1 and len(tokens) < num_channels and len(data) <= expected:
                raise MotionFormatError(
                    path, f"truncated BVH: frame {k} (line {lineno}) has {len(tokens)} of {num_channels} values"
                )
            raise MotionFormatError(
                path,
                f"frame {k} (line {lineno}) has {len(tokens)} values, the hierarchy declares {num_channels} channels",
            )
    if len(data) < expected:
        raise MotionFormatError(path, f"truncated BVH: MOTION section has {len(data)} frames, expected {expected}")
    if len(data) > expected:
        raise MotionFormatError(path, f"MOTION section has {len(data)} frames, 'Frames:' says {expected}")
    try:
        values = np.array([t for tokens in split for t in tokens], dtype=np.float64)
    except ValueError:
        for k, (tokens, (lineno, _)) in enumerate(zip(split, data, strict=False)):
            for t in tokens:
                try:
                    float(t)
                except ValueError:
                    raise MotionFormatError(
                        path, f"non-numeric value {t[:30]!r} in frame {k} (line {lineno})"
                    ) from None
        raise  # pragma: no cover - np.array and float() agree on what is a number
    values = values.reshape(expected, num_channels)
    if not np.all(np.isfinite(values)):
        k = int(np.flatnonzero(~np.all(np.isfinite(values), axis=1))[0])
        raise MotionFormatError(path, f"NaN or inf in frame {k} (line {data[k][0]})")
    return frame_time, values


def parse_bvh(path: str, raw: bytes) -> BVHData:
    """Parse BVH bytes (``path`` names the file in errors)."""
    text = _decode(path, raw)
    m = re.search(r"(?m)^\s*MOTION\s*$", text)
    if not m:
        _parse_hierarchy(path, text)  # names the problem when the hierarchy itself is cut or bad
        raise MotionFormatError(path, "truncated BVH: no MOTION section after the hierarchy")
    names, parents, offsets, channels, end_sites = _parse_hierarchy(path, text[: m.start()])
    num_channels = sum(len(c) for c in channels)
    if num_channels == 0:
        raise MotionFormatError(path, "BVH hierarchy declares no channels")
    first_line = text.count("\n", 0, m.end()) + 1
    # Normalise line endings: the CMU files mix CRLF and LF.
    lines = text[m.end() :].replace("\r\n", "\n").replace("\r", "\n").split("\n")
    if lines and not lines[0].strip():
        lines = lines[1:]
        first_line += 1
    frame_time, values = _parse_motion(path, lines, first_line, num_channels)
    return BVHData(
        names=names,
        parents=np.asarray(parents, dtype=np.int64),
        offsets=np.stack(offsets).astype(np.float64),
        channels=channels,
        end_sites=end_sites,
        frame_time=frame_time,
        values=values,
    )


def read_bvh(path: str) -> BVHData:
    """Read and parse a BVH file. Errors are ``MotionFormatError`` naming ``path``."""
    try:
        with open(path, "rb") as handle:
            raw = handle.read()
    except OSError as err:
        raise MotionFormatError(path, f"cannot read file ({err.strerror or err})") from None
    return parse_bvh(str(path), raw)


# ---------------------------------------------------------------------------- kinematics
def _axis_rotation(axis: int, degrees: np.ndarray) -> np.ndarray:
    """(T,) angles in degrees -> (T, 3, 3) rotations about x (0), y (1) or z (2)."""
    a = np.deg2rad(degrees)
    c, s = np.cos(a), np.sin(a)
    out = np.zeros(a.shape + (3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    out[..., axis, axis] = 1.0
    out[..., i, i] = c
    out[..., j, j] = c
    out[..., i, j] = -s
    out[..., j, i] = s
    return out


def local_transforms(bvh: BVHData) -> tuple[np.ndarray, np.ndarray]:
    """(T, J, 3, 3) local rotations and (T, J, 3) local translations (file units)."""
    t, jn = bvh.num_frames, len(bvh.names)
    rot = np.broadcast_to(np.eye(3), (t, jn, 3, 3)).copy()
    trans = np.broadcast_to(bvh.offsets, (t, jn, 3)).copy()
    for j, (chans, cols) in enumerate(zip(bvh.channels, bvh.channel_columns(), strict=False)):
        for name, col in zip(chans, cols, strict=False):
            if name in _ROTATION_CHANNELS:
                rot[:, j] = rot[:, j] @ _axis_rotation(_ROTATION_CHANNELS[name], bvh.values[:, col])
            else:
                trans[:, j, _POSITION_CHANNELS[name]] = bvh.values[:, col]
    return rot, trans


def world_positions(
    bvh: BVHData, scale: float = CMU_SCALE, path: str = "bvh", include_end_sites: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Forward kinematics.

    Returns (positions, world_rotations): (T, J, 3) world joint positions in metres
    (file units × ``scale``) and (T, J, 3, 3) world rotations. With ``include_end_sites``
    the End Sites are appended as extra columns of ``positions`` (in ``bvh.end_sites`` order).
    """
    if not np.isfinite(scale) or scale <= 0:
        raise MotionFormatError(path, f"BVH scale must be positive, got {scale}")
    rot, trans = local_transforms(bvh)
    t, jn = bvh.num_frames, len(bvh.names)
    world_r = np.empty((t, jn, 3, 3))
    world_p = np.empty((t, jn, 3))
    with np.errstate(over="ignore", invalid="ignore"):
        for j, p in enumerate(bvh.parents):
            if p < 0:
                world_r[:, j] = rot[:, j]
                world_p[:, j] = trans[:, j]
            else:
                world_r[:, j] = world_r[:, p] @ rot[:, j]
                world_p[:, j] = world_p[:, p] + np.einsum("tab,tb->ta", world_r[:, p], trans[:, j])
        positions = world_p
        if include_end_sites and bvh.end_sites:
            ends = [world_p[:, p] + np.einsum("tab,b->ta", world_r[:, p], off) for p, off in bvh.end_sites]
            positions = np.concatenate([world_p, np.stack(ends, axis=1)], axis=1)
        positions = positions * scale
    if not np.all(np.isfinite(positions)):
        raise MotionFormatError(path, "BVH values too large: joint positions overflow")
    reach = float(np.abs(positions).max(initial=0.0))
    if reach > MAX_REACH_M:  # also keeps the float32 Motion arrays finite
        raise MotionFormatError(
            path, f"BVH values too large: a joint lies {reach:.3g} m from the origin (scale {scale})"
        )
    return positions, world_r
