"""Tokenizer speed on the CPU: encode/decode frames per second for the paper and demo presets,
and edit-to-decoded latency of ``LiveDecoder`` on a 600-frame clip next to a full decode.

    python benchmarks/bench_tokenizer.py [--threads 2] [--repeats 20] [--json]
    python benchmarks/bench_tokenizer.py --sampler [--threads 1]   # training crops per millisecond

Speed does not depend on the weights, so the paper preset runs with random weights; the
deviation of a live edit from a true full decode does, so it is measured with the shipped
demo checkpoint (and with random paper weights, for scale), in feature units and as joint
position error through the default body. Numbers on a machine shared with other work are
inflated: compare the ratios measured side by side in one run.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np
import torch

from motionscope.engine.tokenizer.autoencoder import FSQAE, PRESETS
from motionscope.engine.tokenizer.checkpoint import TokenizerCheckpoint, load_checkpoint
from motionscope.engine.tokenizer.codec import MotionTokenizer, TokenSequence
from motionscope.engine.tokenizer.live import LiveDecoder
from motionscope.engine.tokenizer.representation import Normalizer

FRAMES = 600


def _median_ms(fn, repeats: int) -> float:
    fn()  # warm-up (allocations, oneDNN kernel selection)
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return 1000 * statistics.median(times)


def _clip_tokens(tok: MotionTokenizer, rng) -> TokenSequence:
    """A plausible token sequence: encode a smooth random feature sequence."""
    t = np.arange(FRAMES) / 30
    feats = np.sin(2 * np.pi * rng.uniform(0.2, 1.0, 85) * t[:, None] + rng.uniform(0, 6, 85))
    with torch.no_grad():
        ids = tok.model.tokenize(torch.from_numpy(feats.astype(np.float32))[None])[0].numpy()
    return TokenSequence(ids, 30.0, tok.ckpt.id, tok.model.config.levels, np.zeros(3, np.float32))


def bench_preset(name: str, ckpt: TokenizerCheckpoint, repeats: int, body=None) -> dict:
    tok = MotionTokenizer(ckpt)
    rng = np.random.default_rng(0)
    x = torch.randn(1, FRAMES, 85)
    with torch.no_grad():
        enc_ms = _median_ms(lambda: tok.model.tokenize(x), repeats)
        tokens = _clip_tokens(tok, rng)
        ids_t = torch.as_tensor(tokens.ids)[None]
        dec_ms = _median_ms(lambda: tok.model.decode_ids(ids_t), repeats)
    live = LiveDecoder(tok, tokens)
    starts = rng.integers(50, FRAMES - 60, repeats + 1)
    out = {
        "preset": name,
        "parameters": sum(p.numel() for p in tok.model.parameters()),
        "encode_fps": FRAMES / enc_ms * 1000,
        "decode_fps": FRAMES / dec_ms * 1000,
        "full_decode_ms": dec_ms,
    }
    for width in (1, 8):
        lat, dev, dev_cm = [], [], []
        for s in starts:
            new = rng.integers(0, tok.model.codebook_size, width)
            t = time.perf_counter()
            live.edit(int(s), new)
            lat.append(time.perf_counter() - t)
            full = tok.decode_features(live.ids)
            dev.append(live.deviation()["max_feature"])
            if body is not None:
                dev_cm.append(_joint_dev_cm(live.features, full, body))
            live.refresh()
        out[f"edit{width}_ms"] = 1000 * statistics.median(lat[1:])
        out[f"edit{width}_max_feature_dev"] = max(dev)
        if dev_cm:
            out[f"edit{width}_max_joint_dev_cm"] = max(dev_cm)
        out[f"edit{width}_speedup"] = dec_ms / out[f"edit{width}_ms"]
    return out


def _joint_dev_cm(a: np.ndarray, b: np.ndarray, body) -> float:
    from motionscope.engine.tokenizer.losses import _kinematics

    with torch.no_grad():
        ja = _kinematics(torch.from_numpy(a)[None], body)[1][:, :22]
        jb = _kinematics(torch.from_numpy(b)[None], body)[1][:, :22]
    return float(100 * (ja - jb).norm(dim=-1).max())


def bench_sampler(repeats: int, batch: int = 32) -> dict:
    """CPU time per training crop: ``CropSampler.batch_at`` (one gather, one batched turn)
    against placing the same crops one by one with ``canonicalize`` (how crops were made
    before), on 200 procedural clips."""
    from motionscope.assets_procedural.motions.library import generate_dataset
    from motionscope.defaults import load_body_model
    from motionscope.engine.tokenizer.data import CropSampler, motion_to_clip
    from motionscope.engine.tokenizer.representation import canonicalize

    clips = [motion_to_clip(m, 30.0) for m in generate_dataset(200, seed=0, body=load_body_model())]
    sampler = CropSampler(clips, crop=64, batch=batch, seed=0, random_heading=True)
    steps = iter(range(10**9))
    batched = _median_ms(lambda: sampler.batch_at(next(steps)), repeats) / batch

    def one_by_one() -> None:
        picks = sampler.picks(next(steps))
        np.stack([canonicalize(clips[c].features[s : s + 64])[0] for c, s in picks])

    single = _median_ms(one_by_one, repeats) / batch
    return {"batch": batch, "batched_ms_per_crop": batched, "one_by_one_ms_per_crop": single}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--sampler", action="store_true", help="time the training crop sampler instead")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    if args.sampler:
        res = bench_sampler(args.repeats)
        if args.json:
            print(json.dumps({"threads": args.threads, **res}))
        else:
            print(
                f"crops of 64 frames, batch {res['batch']}, {args.threads} thread(s): "
                f"{res['batched_ms_per_crop']:.3f} ms a crop batched, {res['one_by_one_ms_per_crop']:.3f} ms one by one"
            )
        return
    from motionscope.cli.tokenizer import DEMO_CHECKPOINT
    from motionscope.defaults import load_body_model

    body = load_body_model()
    torch.manual_seed(0)
    results = []
    paper = FSQAE(PRESETS["paper"]).eval()
    results.append(
        bench_preset(
            "paper (random weights)",
            TokenizerCheckpoint(paper, Normalizer.identity(), 30.0, "paper", "random"),
            args.repeats,
        )
    )
    if DEMO_CHECKPOINT.exists():
        results.append(bench_preset("demo (shipped checkpoint)", load_checkpoint(DEMO_CHECKPOINT), args.repeats, body))
    else:
        demo = FSQAE(PRESETS["demo"]).eval()
        results.append(
            bench_preset(
                "demo (random weights)",
                TokenizerCheckpoint(demo, Normalizer.identity(), 30.0, "demo", "random"),
                args.repeats,
            )
        )
    if args.json:
        print(json.dumps({"threads": args.threads, "frames": FRAMES, "results": results}))
        return
    print(f"{FRAMES}-frame clip, {args.threads} CPU threads, median of {args.repeats}")
    for r in results:
        print(f"\n{r['preset']}: {r['parameters']:,} parameters")
        print(
            f"  encode {r['encode_fps']:10.0f} frames/s   decode {r['decode_fps']:10.0f} frames/s   "
            f"full decode {r['full_decode_ms']:.1f} ms"
        )
        for w in (1, 8):
            line = (
                f"  edit {w} token(s) -> decoded: {r[f'edit{w}_ms']:.1f} ms ({r[f'edit{w}_speedup']:.1f}x faster "
                f"than a full decode); max deviation from a full decode {r[f'edit{w}_max_feature_dev']:.2e}"
            )
            if f"edit{w}_max_joint_dev_cm" in r:
                line += f" ({r[f'edit{w}_max_joint_dev_cm']:.3f} cm of joint position)"
            print(line)


if __name__ == "__main__":
    main()
