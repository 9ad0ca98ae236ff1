"""``motionscope info FILE``: what a motion file holds.

Format, frames, fps, duration, joints (count, SMPL-X ids and names), and value ranges:
per SMPL-X parameter group (radians; transl in metres) and joint extents in metres.
``--json`` prints the same as one JSON object.
"""

from __future__ import annotations

import argparse

from motionscope.cli.common import UserError, add_input_arguments, print_json, read_input

#: Metadata keys worth showing (the rest stays in --json's "meta").
_SHOWN_META = ("prompt", "labels", "category", "skeleton", "gender")


def _frame_runs(frames: list[int]) -> str:
    """[0, 1, 2, 5] -> '0-2, 5'."""
    runs: list[list[int]] = []
    for f in frames:
        if runs and f == runs[-1][1] + 1:
            runs[-1][1] = f
        else:
            runs.append([f, f])
    return ", ".join(f"{a}-{b}" if b > a else f"{a}" for a, b in runs)


def bvh_rows(meta: dict) -> list[tuple[str, str]]:
    """What ``info`` says about how a BVH was read: its unit, its root, an added T-pose."""
    rows = []
    if "bvh_units" in meta:
        given = meta["bvh_units"] == "given"
        units = f"{meta['bvh_scale']:g} m per unit" + (" (given)" if given else f", {meta['bvh_units']}")
        rows.append(("units", units))
    if meta.get("bvh_root_offset_added"):
        rows.append(("root", "position channels read as a displacement from the root's OFFSET (the exporter's way)"))
    tpose = meta.get("bvh_tpose_frames") or []
    if tpose:
        what = f"file frame{'s' if len(tpose) > 1 else ''} {_frame_runs(tpose)}"
        if meta.get("tpose_dropped"):
            rows.append(("t-pose", f"added before the take: {what}, dropped (--keep-tpose keeps it)"))
        else:
            rows.append(("t-pose", f"added before the take: {what}, kept (frames {_frame_runs(meta['tpose_frames'])})"))
    return rows


def _range(arr) -> list[float]:
    import numpy as np

    finite = arr[np.isfinite(arr)]
    if finite.size == 0:
        return [float("nan"), float("nan")]
    return [round(float(finite.min()), 6) + 0.0, round(float(finite.max()), 6) + 0.0]  # no "-0"


def describe(motion) -> dict:
    """The facts ``info`` reports about a ``Motion``, as a JSON-ready dict."""
    import numpy as np

    from motionscope.engine.motion import PARAM_FIELDS
    from motionscope.engine.skeleton import SMPLX_JOINT_NAMES

    out = {
        "file": motion.meta.get("source"),
        "format": motion.meta.get("format"),
        "frames": motion.num_frames,
        "fps": float(motion.fps),
        "duration_s": round(motion.duration, 6),
        "has_params": motion.has_params,
        "has_joints": motion.has_joints,
    }
    if motion.has_params:
        params = {}
        for name in PARAM_FIELDS:
            arr = getattr(motion, name)
            if arr is not None:
                params[name] = {
                    "shape": list(arr.shape),
                    "unit": "m" if name == "transl" else "rad",
                    "range": _range(arr),
                }
        if motion.betas is not None:
            params["betas"] = {"shape": list(motion.betas.shape), "unit": "", "range": _range(motion.betas)}
        out["params"] = params
    if motion.has_joints:
        j = motion.joints
        out["joints"] = {
            "count": int(j.shape[1]),
            "ids": list(motion.joint_ids),
            "names": [SMPLX_JOINT_NAMES[i] for i in motion.joint_ids],
            "extent_m": {axis: _range(j[..., k]) for k, axis in enumerate("xyz")},
            "missing_values": int(np.isnan(j).sum()),
        }
        if "bvh_joint_names" in motion.meta:
            out["joints"]["source_names"] = list(motion.meta["bvh_joint_names"])
    out["meta"] = {k: v for k, v in motion.meta.items() if k not in ("source", "format", "bvh_joint_names")}
    return out


def _fmt_range(r: list[float]) -> str:
    return f"[{r[0]:.4g}, {r[1]:.4g}]"


def fit_summary(report: dict) -> str:
    """One line for a ``motionscope fit`` report (``meta["fit"]``)."""
    parts = [f"{report['recipe']} recipe", f"{report['mpjpe_mm']:.2f} mm to the targets"]
    if "body_mpjpe_mm" in report:
        parts[-1] += f" (the body's own skeleton: {report['body_mpjpe_mm']:.2f} mm)"
    if "input_mpjpe_mm" in report:
        parts[-1] += f" (to the unfiltered input: {report['input_mpjpe_mm']:.2f} mm)"
    if report.get("fit_shape"):
        parts.append("shape fitted")
    if report.get("fit_bones"):
        changes = report.get("bone_length_change_cm", {})
        largest = sorted(changes.items(), key=lambda kv: -abs(kv[1]))[:3]
        parts.append("bone lengths fitted (largest: " + ", ".join(f"{k} {v:+.1f} cm" for k, v in largest) + ")")
    if report.get("lowpass_hz"):
        parts.append(f"low-pass {report['lowpass_hz']:g} Hz")
    if report.get("frames_without_joints"):
        runs = ", ".join(f"{a}-{b}" if b > a else f"{a}" for a, b in report.get("frames_without_joints_ranges", [])[:4])
        parts.append(f"{report['frames_without_joints']} frames without joints, interpolated ({runs})")
    parts.append(f"{report['iterations']} iterations, {report['seconds']:.2f} s")
    return ", ".join(parts)


def print_text(info: dict) -> None:
    rows = [
        ("file", info["file"]),
        ("format", info["format"]),
        ("frames", info["frames"]),
        ("fps", f"{info['fps']:g}"),
        ("duration", f"{info['duration_s']:.3f} s"),
    ]
    for name, p in info.get("params", {}).items():
        unit = f" {p['unit']}" if p["unit"] else ""
        rows.append((name, f"{tuple(p['shape'])} range {_fmt_range(p['range'])}{unit}"))
    if "joints" in info:
        jn = info["joints"]
        names = jn.get("source_names")
        listing = ", ".join(
            f"{i} {n}" + (f" ({s})" if names else "")
            for i, n, s in zip(jn["ids"], jn["names"], names or jn["names"], strict=False)
        )
        rows.append(("joints", f"{jn['count']}: {listing}"))
        rows.append(("extent", "  ".join(f"{a} {_fmt_range(r)}" for a, r in jn["extent_m"].items()) + " m"))
        if jn["missing_values"]:
            rows.append(("missing", f"{jn['missing_values']} NaN coordinates"))
    else:
        rows.append(
            ("joints", "none stored (computed from the parameters by a body model: motionscope export --to joints)")
        )
    for key in _SHOWN_META:
        if key in info["meta"] and info["meta"][key] not in (None, [], ""):
            rows.append((key, info["meta"][key]))
    rows += bvh_rows(info["meta"])
    if isinstance(info["meta"].get("fit"), dict):
        rows.append(("fit", fit_summary(info["meta"]["fit"])))
    width = max(len(k) for k, _ in rows)
    for key, value in rows:
        print(f"{key:<{width}}  {value}")


def token_file_info(path: str) -> dict | None:
    """What a token file (``motionscope tokenizer encode``, a saved token scrubber edit) holds,
    or None when ``path`` is not one."""
    import numpy as np

    from motionscope.engine.io.formats import TOKEN_FILE_FORMAT

    try:
        with np.load(path, allow_pickle=False) as z:
            if "format" not in z.files or str(z["format"]) != TOKEN_FILE_FORMAT:
                return None
            ids, fps = np.asarray(z["ids"]), float(z["fps"])
            levels = [int(v) for v in np.asarray(z["levels"]).reshape(-1)]
            return {
                "file": path,
                "format": "tokens",
                "tokens": int(ids.size),
                "fps": fps,
                "duration_s": round(ids.size / fps, 6),
                "checkpoint_id": str(z["checkpoint_id"]),
                "fsq_levels": levels,
                "codebook_size": int(np.prod(levels)) if levels else 0,
                "distinct_ids": int(np.unique(ids).size),
                "source": str(z["source"]) if "source" in z.files else "",
            }
    except Exception:  # noqa: BLE001 - not an npz, or not one of ours: the motion reader says why
        return None


def run(args: argparse.Namespace) -> int:
    try:
        info = describe(read_input(args))
    except UserError:
        tokens = token_file_info(args.file) if args.file.lower().endswith(".npz") else None
        if tokens is None:
            raise
        if args.json:
            print_json(tokens)
        else:
            rows = [
                ("file", tokens["file"]),
                ("format", "motionscope token file (FSQ ids; decode it with motionscope tokenizer decode)"),
                (
                    "tokens",
                    f"{tokens['tokens']} at {tokens['fps']:g} fps ({tokens['duration_s']:.3f} s), "
                    f"{tokens['distinct_ids']} distinct ids",
                ),
                (
                    "codebook",
                    f"levels {tokens['fsq_levels']} ({tokens['codebook_size']} codes), "
                    f"checkpoint {tokens['checkpoint_id']}",
                ),
            ]
            if tokens["source"]:
                rows.append(("source", tokens["source"]))
            width = max(len(k) for k, _ in rows)
            for key, value in rows:
                print(f"{key:<{width}}  {value}")
        return 0
    if args.json:
        print_json(info)
    else:
        print_text(info)
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "info",
        help="show what a motion file holds",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_input_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)
