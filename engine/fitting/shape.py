"""The skeleton from target joints with the pose held: betas, and bone lengths, each an exact
linear least squares.

SMPL-X rest joints are linear in betas (``J_regressor @ (v_template + shapedirs @ betas)``),
and with the global joint rotations G fixed, each posed joint is
``p_k = transl + sum_{a in chain(k)} G_parent(a) (offset_a + D_a betas)``, where ``D_a`` is the
change of bone ``a`` per unit of each beta. So betas and the per-frame translations solve one
small linear system; translations are eliminated per frame (they absorb the mean residual).

Bone lengths are the same system with ``D_a`` the bone's unit rest direction: a joint set of
another skeleton (CMU's torso is ~40 cm hip to head, SMPL-X's ~65 cm) is matched by
lengthening or shortening SMPL-X's bones instead of folding its joints. A length is what a
rotation cannot change, so it is identified by the data (a bone's direction is not: a fixed
bend reads the same as a bent bone, which is why directions stay SMPL-X's). The lengths are
a device of the fit: the SMPL-X parameters it writes are for the body's own skeleton.
"""

from __future__ import annotations

from typing import TYPE_CHECKING
import torch

from motionscope.engine.fitting.targets import FitTargets, ancestors_or_self
from motionscope.engine.skeleton import NUM_JOINTS, SMPLX_PARENTS

if TYPE_CHECKING:
    from motionscope.engine.body_model import BodyModel

Tensor = torch.Tensor

_PARENTS = [max(p, 0) for p in SMPLX_PARENTS]
#: A bone may shrink to this fraction of its rest length, never to nothing or inside out.
MIN_LENGTH_FRACTION = 0.2


def joint_shapedirs(body: BodyModel) -> Tensor:
    """(55, 3, S) change of each rest joint per unit beta."""
    return torch.einsum("jv,vcs->jcs", body.J_regressor, body.shapedirs)


def _parent_frames(global_rotmats: Tensor) -> Tensor:
    """(T, 55, 3, 3) each joint's parent's world rotation (the identity for the root)."""
    g_parent = global_rotmats[:, _PARENTS].clone()
    g_parent[:, 0] = torch.eye(3, dtype=global_rotmats.dtype, device=global_rotmats.device)
    return g_parent


def _chains(targets: FitTargets, dtype: torch.dtype, device: torch.device | str | None) -> Tensor:
    """(F, 55): 1 where joint a lies on fitting joint k's chain to the root (itself included)."""
    chain = torch.zeros(len(targets.fit_ids), NUM_JOINTS, dtype=dtype, device=device)
    for k, joint in enumerate(targets.fit_ids):
        chain[k, ancestors_or_self(joint)] = 1.0
    return chain


def _solve_with_translation(q: Tensor, base: Tensor, targets: FitTargets, ridge: Tensor) -> tuple[Tensor, Tensor]:
    """Least squares ``targets ~ base + q @ x + transl_t`` with each frame's translation
    eliminated (centred on the frame's mean), plus ``ridge`` (S, S) on x.

    q (T, F, 3, S) d p_k / d x; base (T, F, 3) the joints without translation or x's terms.
    Returns (x (S,), transl (T, 3)).
    """
    m = targets.mask.to(q.dtype)[..., None]  # (T, F, 1)
    count = m.sum(1, keepdim=True).clamp_min(1)  # (T, 1, 1)
    y = targets.joints - base
    y_c = (y - (y * m).sum(1, keepdim=True) / count) * m
    q_c = (q - (q * m[..., None]).sum(1, keepdim=True) / count[..., None]) * m[..., None]
    a = q_c.reshape(-1, q.shape[-1])
    x = torch.linalg.solve(a.T @ a + ridge, a.T @ y_c.reshape(-1))
    pred = base + torch.einsum("tkcs,s->tkc", q, x)
    return x, ((targets.joints - pred) * m).sum(1) / count[:, 0]


def solve_betas(
    body: BodyModel,
    targets: FitTargets,
    global_rotmats: Tensor,
    joints: Tensor,
    transl: Tensor,
    betas: Tensor,
    prior: float,
    limit: float | None = None,
) -> tuple[Tensor, Tensor]:
    """Best betas and translations for the current global rotations.

    Args:
        body: BodyModel.
        targets: prepared targets (T, F).
        global_rotmats: (T, 55, 3, 3) world rotations of the current state.
        joints: (T, 55, 3) current joints (made with ``betas`` and ``transl``).
        transl: (T, 3) current translation; betas: (S,) current betas.
        prior: ridge weight (m^2 per frame): cost += prior * T * |betas|^2.
        limit: when a beta would exceed +-limit, the ridge is tripled until none does.
    Returns:
        (betas (S,), transl (T, 3)).
    """
    sj = joint_shapedirs(body).to(joints.dtype)  # (55, 3, S)
    bone = sj - sj[_PARENTS]
    bone[0] = sj[0]  # the root "bone" is the rest pelvis
    moved = torch.einsum("tacd,ads->tacs", _parent_frames(global_rotmats), bone)  # (T, 55, 3, S)
    q = torch.einsum("ka,tacs->tkcs", _chains(targets, joints.dtype, joints.device), moved)
    base = joints[:, list(targets.fit_ids)] - transl[:, None] - torch.einsum("tkcs,s->tkc", q, betas)
    eye = torch.eye(q.shape[-1], dtype=q.dtype, device=q.device)
    # The weakest ridge whose solution stays within +-limit: unbiased for plausible shapes,
    # bounded where the betas would absorb a skeleton's different joint placement.
    weight = prior
    for _ in range(12):
        new_betas, new_transl = _solve_with_translation(q, base, targets, weight * targets.num_frames * eye)
        if limit is None or float(new_betas.abs().max()) <= limit:
            break
        weight *= 3.0
    return new_betas, new_transl


def bone_directions(rest: Tensor) -> tuple[Tensor, Tensor]:
    """Rest joints (55, 3) -> each bone's unit direction parent -> joint (55, 3) and length
    (55,), metres; the root's "bone" has length 0 and no direction."""
    vec = rest - rest[_PARENTS]
    vec[0] = 0.0
    length = vec.norm(dim=-1)
    return vec / length.clamp_min(1e-9)[:, None], length


def length_changes(rest: Tensor, fractions: dict[int, float]) -> Tensor:
    """(55,) metres: bone j (named by its child joint) lengthened by ``fractions[j]`` of its
    rest length (negative: shortened), the others unchanged. With ``rest_offsets``, a
    skeleton of other proportions (for tests and benchmarks of ``solve_bone_lengths``)."""
    _, length = bone_directions(rest)
    changes = torch.zeros_like(length)
    for joint, fraction in fractions.items():
        changes[joint] = fraction * length[joint]
    return changes


def rest_offsets(rest: Tensor, changes: Tensor) -> Tensor:
    """(55, 3) how far each rest joint moves when bone a grows by ``changes[a]`` metres
    (55,) along its direction: a joint moves with every bone above it."""
    unit, _ = bone_directions(rest)
    step = changes[:, None] * unit
    out = torch.zeros_like(rest)
    for j in range(1, NUM_JOINTS):  # parents come first in SMPL-X order
        out[j] = out[SMPLX_PARENTS[j]] + step[j]
    return out


def solve_bone_lengths(
    rest: Tensor,
    targets: FitTargets,
    global_rotmats: Tensor,
    joints: Tensor,
    transl: Tensor,
    changes: Tensor,
    prior: float,
) -> tuple[Tensor, Tensor]:
    """Best bone-length changes and translations for the current global rotations.

    Args:
        rest: (55, 3) rest joints of the body with its betas, without length changes.
        targets, global_rotmats, joints, transl: as in ``solve_betas``; ``joints`` made with
            the current ``changes``.
        changes: (55,) current length change of each bone (metres; 0 for the root).
        prior: ridge weight (m^2 per frame) on the changes: cost += prior * T * |changes|^2.
    Returns:
        (changes (55,), transl (T, 3)): only bones on a fitting joint's chain change; none
        shrinks below ``MIN_LENGTH_FRACTION`` of its rest length.
    """
    unit, length = bone_directions(rest.to(joints.dtype))
    moved = torch.einsum("tacd,ad->tac", _parent_frames(global_rotmats), unit)  # (T, 55, 3)
    chain = _chains(targets, joints.dtype, joints.device)
    bones = [a for a in range(1, NUM_JOINTS) if bool(chain[:, a].any()) and float(length[a]) > 1e-6]
    q = chain[None, :, None, bones] * moved[:, None, bones].transpose(-1, -2)  # (T, F, 3, B)
    current = changes[bones].to(joints.dtype)
    base = joints[:, list(targets.fit_ids)] - transl[:, None] - torch.einsum("tkcs,s->tkc", q, current)
    eye = torch.eye(len(bones), dtype=q.dtype, device=q.device)
    solved, new_transl = _solve_with_translation(q, base, targets, prior * targets.num_frames * eye)
    out = torch.zeros_like(changes, dtype=joints.dtype)
    out[bones] = torch.maximum(solved, -(1 - MIN_LENGTH_FRACTION) * length[bones])
    return out, new_transl
