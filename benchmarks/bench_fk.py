"""Forward kinematics speed: motionscope's BodyModel against smplx on the same body file.

10,000 random frames (body, hands, jaw, eyes; one shape for the clip, as a fit or a
decoder uses it) go through:

- BodyModel joints only (``forward``, ``return_verts=False``): what fitting losses and the
  tokenizer's global loss need;
- BodyModel with vertices (``return_verts=True``), in chunks;
- smplx's SMPLX forward on the same chunks (it always skins the mesh).

Prints wall-clock ms, frames/s and process CPU ms per variant, and the agreement of the
joints. Timings on a
shared machine are inflated by whatever else runs; compare the ratios, which are measured
side by side in one run.

    .venv/bin/python benchmarks/bench_fk.py [--frames 10000] [--chunk 500] [--threads 2]
        [--body-model PATH] [--repeats 2]
"""

from __future__ import annotations

import argparse
import time
import warnings

import torch

from motionscope.cli.common import add_body_model_argument
from motionscope.defaults import default_body_path, load_body_model


def _params(frames: int, seed: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    r = lambda *s, scale: torch.randn(*s, generator=g) * scale  # noqa: E731
    return {
        "global_orient": r(frames, 3, scale=0.5),
        "body_pose": r(frames, 63, scale=0.3),
        "transl": r(frames, 3, scale=1.0),
        "left_hand_pose": r(frames, 45, scale=0.2),
        "right_hand_pose": r(frames, 45, scale=0.2),
        "jaw_pose": r(frames, 3, scale=0.1),
        "leye_pose": r(frames, 3, scale=0.1),
        "reye_pose": r(frames, 3, scale=0.1),
    }


def _best_of(repeats: int, fn) -> tuple[tuple[float, float], object]:
    """Best wall-clock time of ``repeats`` runs, with the process CPU time of that run
    (all threads; on a busy machine wall time grows while CPU time stays nearer the truth)."""
    best, out = (float("inf"), float("inf")), None
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        best = min(best, (wall, cpu))
    return best, out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=10_000)
    parser.add_argument("--chunk", type=int, default=500, help="frames per call when skinning vertices")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=2, help="report the best of this many runs")
    add_body_model_argument(parser)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    path = args.body_model or default_body_path()
    body = load_body_model(path)
    params = _params(args.frames)
    betas = torch.randn(1, 10, generator=torch.Generator().manual_seed(1))
    chunks = [slice(i, min(i + args.chunk, args.frames)) for i in range(0, args.frames, args.chunk)]

    rows = []
    with torch.no_grad():
        t, joints = _best_of(args.repeats, lambda: body(**params, betas=betas).joints)
        rows.append(("motionscope joints only", t, f"1 call of {args.frames}"))

        def ours_verts():
            return [body(**{k: v[c] for k, v in params.items()}, betas=betas, return_verts=True).joints for c in chunks]

        t, _ = _best_of(args.repeats, ours_verts)
        rows.append(("motionscope joints + vertices", t, f"{len(chunks)} calls of {args.chunk}"))

        try:
            import smplx
        except ImportError:
            smplx = None
        if smplx is not None:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                models = {
                    n: smplx.create(str(path), "smplx", use_pca=False, batch_size=n, num_betas=10)
                    for n in {c.stop - c.start for c in chunks}
                }

            def theirs():
                return [
                    models[c.stop - c.start](
                        **{k: v[c] for k, v in params.items()},
                        betas=betas.expand(c.stop - c.start, -1),
                        return_verts=True,
                    ).joints[:, :55]
                    for c in chunks
                ]

            t, ref = _best_of(args.repeats, theirs)
            rows.append(("smplx (always skins vertices)", t, f"{len(chunks)} calls of {args.chunk}"))
            max_diff = float((torch.cat(ref) - joints).abs().max())
        else:
            max_diff = None

    print(f"forward kinematics, {args.frames} frames, {args.threads} threads, body {path}")
    print(f"{'variant':32s} {'wall ms':>10s} {'frames/s':>10s} {'cpu ms':>10s}  calls")
    for name, (wall, cpu), calls in rows:
        print(f"{name:32s} {wall * 1e3:10.1f} {args.frames / wall:10.0f} {cpu * 1e3:10.1f}  {calls}")
    if len(rows) == 3:
        print(
            f"wall-time ratios: smplx / motionscope-with-vertices = {rows[2][1][0] / rows[1][1][0]:.2f}, "
            f"smplx / motionscope-joints-only = {rows[2][1][0] / rows[0][1][0]:.1f}"
        )
    if max_diff is not None:
        print(f"max |joints motionscope - smplx| = {max_diff:.2e} m")


if __name__ == "__main__":
    main()
