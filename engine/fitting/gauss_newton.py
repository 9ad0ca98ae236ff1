"""The default recipe's optimiser: Levenberg-Marquardt on all frames at once, analytic Jacobian.

Cost (least squares, metres and radians):

    E = sum_{t,k} mask_tk |p_tk - y_tk|^2  +  angvel_weight * sum_{t,j} |log(R_tj^T R_t+1,j) * fps|^2
        + pose_prior * sum_{t, j > 0} |log R_tj|^2

over observed fitting joints k and posed joints j (pelvis + 21 body joints, local rotations;
the prior leaves the root free).

Parameterisation: each step perturbs joint j's world frame by a small rotation delta_j about
the joint (and the translation by a vector), which moves every fitting joint k below j by
``delta_j x (p_k - p_j)``. So the Jacobian of a frame is the tree's ancestor pattern filled
with skew matrices of joint offsets: no autograd, one batched build for all frames. The
update is applied on the manifold, ``R_j <- exp(G_parent^T delta_j) R_j``.

The data term makes frames independent; the angular-velocity term couples neighbours. Each
iteration solves the (T, 69, 69) per-frame normal equations with the smoothness term
linearised around the current neighbours (a block-Jacobi step, exact for the data term), and
a per-frame Marquardt damping that grows where a step did not lower the frame's cost and
shrinks where it did (rejected frames are rolled back).
"""

from __future__ import annotations

from typing import Callable, TYPE_CHECKING
import torch

from motionscope.engine.fitting.losses import relative_rotations
from motionscope.engine.fitting.targets import POSED_JOINTS, FitTargets, ancestors_or_self, descendant_mask
from motionscope.engine.rotations import axis_angle_to_matrix, geodesic_angle, matrix_to_axis_angle
from motionscope.engine.skeleton import NUM_JOINTS, SMPLX_PARENTS

if TYPE_CHECKING:
    from motionscope.engine.body_model import BodyModel

Tensor = torch.Tensor


def skew(v: Tensor) -> Tensor:
    """(..., 3) -> (..., 3, 3) cross-product matrices, skew(a) @ b = a x b."""
    x, y, z = v.unbind(-1)
    o = torch.zeros_like(x)
    return torch.stack([o, -z, y, z, o, -x, -y, x, o], dim=-1).reshape(*v.shape, 3)


class PoseState:
    """Local rotations (T, P, 3, 3) of the posed joints, translation (T, 3), betas (S,) or None,
    rest_offsets (55, 3) or None (a retargeted skeleton, ``shape.rest_offsets``), and the
    forward kinematics of that state (joints (T, 55, 3), global rotations)."""

    def __init__(
        self, body: BodyModel, rotmats: Tensor, transl: Tensor, betas: Tensor | None, rest_offsets: Tensor | None = None
    ):
        self.body = body
        self.rotmats = rotmats
        self.transl = transl
        self.betas = betas
        self.rest_offsets = rest_offsets
        self._full = torch.eye(3, dtype=rotmats.dtype, device=rotmats.device).repeat(rotmats.shape[0], NUM_JOINTS, 1, 1)
        self.update_kinematics()

    def update_kinematics(self) -> None:
        self._full[:, list(POSED_JOINTS)] = self.rotmats
        out = self.body.joints_from_rotmats(self._full, self.transl, self.betas, rest_offsets=self.rest_offsets)
        self.joints, self.global_rotmats = out.joints, out.rotmats


class LevenbergMarquardt:
    """Minimise the default recipe's cost for one batch of frames (see module docstring).

    Args:
        targets: prepared targets (T frames, F fitting joints).
        fps: frame rate (the angular velocity's time step).
        angvel_weight: weight of the squared angular-velocity term (m^2 s^2: it trades metres
            of joint error against rad/s of joint rotation speed).
        damping: initial Marquardt damping factor (relative to the normal matrix's diagonal).
        max_step: cap on each joint's rotation step, radians.
        pair_mask: (T-1,) bool, False between frames of different sequences.
        pose_prior: weight (m^2 / rad^2) of the squared rotation angle of each body joint
            (not the root), pulling redundant or unobservable directions to rest.
    """

    #: absolute damping floor (m^2), keeps directions nothing observes (twists of straight
    #: limbs, joints with no observed child) where they are
    DAMPING_FLOOR = 1e-6

    def __init__(
        self,
        targets: FitTargets,
        fps: float,
        angvel_weight: float,
        damping: float,
        max_step: float,
        pair_mask: Tensor | None = None,
        pose_prior: float = 0.0,
    ):
        self.targets = targets
        self.pose_prior = float(pose_prior)
        self.fps = float(fps)
        self.angvel_weight = float(angvel_weight)
        self.max_step = float(max_step)
        dev, dt = targets.joints.device, targets.joints.dtype
        t = targets.num_frames
        self.fit_idx = torch.as_tensor(targets.fit_ids, device=dev)
        self.posed_idx = torch.as_tensor(POSED_JOINTS, device=dev)
        self.parent_idx = torch.as_tensor([max(SMPLX_PARENTS[j], 0) for j in POSED_JOINTS], device=dev)
        self.is_root = torch.as_tensor([SMPLX_PARENTS[j] < 0 for j in POSED_JOINTS], device=dev)
        below = torch.as_tensor(descendant_mask(targets.fit_ids), dtype=dt, device=dev)  # (F, P)
        self.jac_pattern = below[None] * targets.mask.to(dt)[:, :, None]  # (T, F, P)
        self.pair_mask = (
            torch.ones(max(t - 1, 0), dtype=torch.bool, device=dev) if pair_mask is None else pair_mask.to(dev)
        )
        self.mu = torch.full((t,), float(damping), dtype=dt, device=dev)

    # ------------------------------------------------------------------ cost
    def residuals(self, state: PoseState) -> tuple[Tensor, Tensor]:
        """Data residuals (T, F, 3) (zero where masked) and angular-velocity residuals
        (T-1, P, 3), the latter already scaled by fps (rad/s), zero across sequence breaks."""
        r = (state.joints[:, self.fit_idx] - self.targets.joints) * self.targets.mask.unsqueeze(-1)
        e = relative_rotations(state.rotmats) * self.fps
        e = e * self.pair_mask.to(e.dtype)[:, None, None]
        return r, e

    def prior_residuals(self, state: PoseState) -> Tensor:
        """(T, P-1, 3) rotation vectors of the body joints' local rotations (root excluded)."""
        return matrix_to_axis_angle(state.rotmats[:, 1:])

    def prior_cost(self, state: PoseState) -> Tensor:
        """(T,) the pose prior's cost per frame (zeros when the prior is off). |log R|^2 is the
        squared rotation angle: the geodesic angle is ~30x cheaper than the full log, and the
        cost is evaluated two or three times per iteration."""
        if not self.pose_prior:
            return state.transl.new_zeros(state.transl.shape[0])
        local = state.rotmats[:, 1:]
        angle = geodesic_angle(local, torch.eye(3, dtype=local.dtype, device=local.device).expand_as(local))
        return self.pose_prior * (angle**2).sum(1)

    def frame_costs(self, r: Tensor, e: Tensor, state: PoseState | None = None) -> Tensor:
        """(T,) cost attributed to each frame: its data term, its pose prior (with ``state``)
        and half of each smoothness pair it belongs to (so the frames' costs sum to the total)."""
        c = (r**2).sum((1, 2))
        if state is not None and self.pose_prior:
            c = c + self.prior_cost(state)
        if e.shape[0]:
            pair = self.angvel_weight * (e**2).sum((1, 2))
            c = c.clone()
            c[:-1] += 0.5 * pair
            c[1:] += 0.5 * pair
        return c

    # ------------------------------------------------------------------ step
    def _pair_tables(self, device: torch.device | str | None) -> None:
        """Where the normal matrix can be non-zero, as flat indices into a (3+3P)^2 matrix.

        Joint blocks (a, b) are non-zero when a is an ancestor of b or a == b (then b's
        subtree is the one both share); each is written once, with its transpose at (b, a).
        """
        p = len(POSED_JOINTS)
        size = 3 * (p + 1)
        ij = torch.arange(3)
        pa, pb = [], []
        for a in range(p):
            for b in range(a, p):
                if POSED_JOINTS[a] in ancestors_or_self(POSED_JOINTS[b]):
                    pa.append(a)
                    pb.append(b)
        pa_t, pb_t = torch.as_tensor(pa), torch.as_tensor(pb)
        rows = 3 * (pa_t + 1)[:, None, None] + ij[None, :, None]  # (Q, 3, 3)
        cols = 3 * (pb_t + 1)[:, None, None] + ij[None, None, :]
        off = pa_t != pb_t
        self._pa, self._pb = pa_t.to(device), pb_t.to(device)
        self._upper = (rows * size + cols).reshape(-1).to(device)
        self._lower = (cols[off] * size + rows[off]).reshape(-1).to(device)
        self._off = off.to(device)
        jr = 3 * (torch.arange(p) + 1)[:, None, None] + ij[None, None, :]  # joint columns
        tr = ij[None, :, None].expand(p, 3, 3)  # transl rows
        self._tr_joint = (tr * size + jr).reshape(-1).to(device)
        self._joint_tr = (jr * size + tr).reshape(-1).to(device)
        self._tr_tr = (ij * size + ij).to(device)
        self._size = size

    def normal_equations(self, state: PoseState, r: Tensor) -> tuple[Tensor, Tensor]:
        """J^T J (T, 3+3P, 3+3P) and J^T r (T, 3+3P) of the data term, from subtree moments.

        With J_kj = -skew(p_k - p_j) for fitting joint k below posed joint j, the block
        (a, b) sums skew(d_ka)^T skew(d_kb) over the joints k below both (below b when a is
        b's ancestor). Written with b's subtree count n, centroid c and scatter C2 it is
        ``tr(C2) I - C2 + n skew(c - p_a)^T skew(c - p_b)``: O(T P depth) work from
        per-subtree moments, never forming the (T, 3F, 3+3P) Jacobian.
        """
        if not hasattr(self, "_pa"):
            self._pair_tables(r.device)
        t, p = r.shape[0], len(POSED_JOINTS)
        pf = state.joints[:, self.fit_idx]  # (T, F, 3)
        pj = state.joints[:, self.posed_idx]  # (T, P, 3)
        w = self.jac_pattern  # (T, F, P) mask * below
        n = w.sum(1)  # (T, P)
        s1 = torch.einsum("tkp,tkc->tpc", w, pf)  # (T, P, 3)
        m2 = torch.einsum("tkp,tkx->tpx", w, (pf[..., :, None] * pf[..., None, :]).reshape(t, -1, 9))
        c = s1 / n.clamp_min(1)[..., None]  # subtree centroids
        scatter = m2.reshape(t, p, 3, 3) - n[..., None, None] * c[..., :, None] * c[..., None, :]
        eye = torch.eye(3, dtype=r.dtype, device=r.device)
        k_sub = torch.diagonal(scatter, dim1=-2, dim2=-1).sum(-1)[..., None, None] * eye - scatter
        a, b = self._pa, self._pb
        cb = c[:, b]
        v, u = cb - pj[:, a], cb - pj[:, b]  # (T, Q, 3)
        outer = u[..., :, None] * v[..., None, :]
        outer.diagonal(dim1=-2, dim2=-1).sub_((u * v).sum(-1, keepdim=True))
        blocks = k_sub[:, b] - n[:, b, None, None] * outer  # (T, Q, 3, 3)
        hess = r.new_zeros(t, self._size * self._size)
        hess[:, self._upper] = blocks.reshape(t, -1)
        hess[:, self._lower] = blocks[:, self._off].reshape(t, -1)  # (b, a) = (a, b)^T by index
        # Translation blocks: J_tr = I on observed rows; J_tr^T J_j = -skew(sum_k d_kj).
        hess[:, self._tr_tr] = self.targets.mask.to(r.dtype).sum(1)[:, None]
        cross = skew(s1 - n[..., None] * pj)  # (T, P, 3, 3)
        hess[:, self._tr_joint] = -cross.reshape(t, -1)
        hess[:, self._joint_tr] = -cross.reshape(t, -1)  # transpose of a skew = minus
        hess = hess.reshape(t, self._size, self._size)
        # Gradient: sum_k r_k (translation), sum_k d_kj x r_k = sum p_k x r_k - p_j x sum r_k.
        rs = torch.einsum("tkp,tkc->tpc", w, r)
        pxr = torch.einsum("tkp,tkc->tpc", w, torch.cross(pf, r, dim=-1))
        g_rot = pxr - torch.cross(pj, rs, dim=-1)
        grad = torch.cat([r.sum(1), g_rot.reshape(t, 3 * p)], dim=1)
        return hess, grad

    def step(self, state: PoseState, r: Tensor, e: Tensor) -> Tensor:
        """Solve the damped normal equations -> (T, 3 + 3P) step (transl, then one rotation
        vector per posed joint in world axes)."""
        hess, grad = self.normal_equations(state, r)
        t, p = r.shape[0], len(POSED_JOINTS)
        if e.shape[0] and self.angvel_weight > 0:
            # e_t = log(R_t^T R_t+1) * fps changes by fps * (C_t delta_{t+1} - A_t delta_t) with
            # A_t = G_j,t^T and C_t = R_t^T G_parent,t+1^T (world-axis steps, small-angle).
            w = self.angvel_weight
            g_joint = state.global_rotmats[:, self.posed_idx]  # (T, P, 3, 3)
            g_parent = state.global_rotmats[:, self.parent_idx].clone()
            g_parent[:, self.is_root] = torch.eye(3, dtype=r.dtype, device=r.device)
            back = (g_joint[:-1] @ e.unsqueeze(-1)).squeeze(-1)  # A_t^T e_t
            fwd = (g_parent[1:] @ (state.rotmats[:-1] @ e.unsqueeze(-1))).squeeze(-1)  # C_t^T e_t
            g_smooth = torch.zeros(t, p, 3, dtype=r.dtype, device=r.device)
            g_smooth[:-1] -= self.fps * back
            g_smooth[1:] += self.fps * fwd
            grad[:, 3:] += w * g_smooth.reshape(t, 3 * p)
            pairs = torch.zeros(t, dtype=r.dtype, device=r.device)
            pm = self.pair_mask.to(r.dtype)
            pairs[:-1] += pm
            pairs[1:] += pm
            torch.diagonal(hess, dim1=1, dim2=2)[:, 3:] += (w * self.fps**2 * pairs)[:, None]

        if self.pose_prior:
            # Residual sqrt(w) log R_j with d(local)/d(world step) = G_parent^T, taking the
            # log's Jacobian as identity (Gauss-Newton; exact near rest, the cost check
            # guards the rest): J^T J = w I per body joint, J^T r = w G_parent log R_j.
            w = self.pose_prior
            g_parent = state.global_rotmats[:, self.parent_idx[1:]]
            log_r = self.prior_residuals(state)
            grad[:, 6:] += w * (g_parent @ log_r.unsqueeze(-1)).squeeze(-1).reshape(t, -1)
            torch.diagonal(hess, dim1=1, dim2=2)[:, 6:] += w
        d = torch.diagonal(hess, dim1=1, dim2=2)
        d.mul_(1 + self.mu[:, None]).add_(self.DAMPING_FLOOR)
        delta = -torch.linalg.solve_ex(hess, grad.unsqueeze(-1))[0].squeeze(-1)
        rot = delta[:, 3:].reshape(t, p, 3)
        norm = rot.norm(dim=-1, keepdim=True)
        rot = rot * (self.max_step / norm.clamp_min(self.max_step))
        return torch.cat([delta[:, :3], rot.reshape(t, 3 * p)], dim=1)

    def apply(self, state: PoseState, delta: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """Move ``state`` by ``delta`` in place; returns the previous (rotmats, transl, joints,
        global_rotmats)."""
        t, p = delta.shape[0], len(POSED_JOINTS)
        prev = (state.rotmats, state.transl, state.joints, state.global_rotmats)
        g_parent = state.global_rotmats[:, self.parent_idx].clone()
        g_parent[:, self.is_root] = torch.eye(3, dtype=delta.dtype, device=delta.device)
        world = delta[:, 3:].reshape(t, p, 3, 1)
        local = (g_parent.transpose(-1, -2) @ world).squeeze(-1)
        state.rotmats = axis_angle_to_matrix(local) @ state.rotmats
        state.transl = state.transl + delta[:, :3]
        state.update_kinematics()
        return prev

    def run(
        self,
        state: PoseState,
        iterations: int,
        tolerance: float,
        on_iteration: Callable[[int, PoseState, Tensor, Tensor], None] | None = None,
        between_iterations: Callable[[int, PoseState], bool] | None = None,
    ) -> int:
        """Iterate until ``iterations`` or the relative cost decrease falls below
        ``tolerance``. ``on_iteration(i, state, r, e)`` is called after each accepted state
        (i = 0 is the initial one). ``between_iterations(i, state)`` may change the state
        (e.g. re-solve the shape); it returns True when it did. Returns iterations done."""
        r, e = self.residuals(state)
        cost = self.frame_costs(r, e, state)
        if on_iteration:
            on_iteration(0, state, r, e)
        done = 0
        for it in range(1, iterations + 1):
            delta = self.step(state, r, e)
            prev_rot, prev_tr, prev_joints, prev_glob = self.apply(state, delta)
            r_new, e_new = self.residuals(state)
            cost_new = self.frame_costs(r_new, e_new, state)
            worse = cost_new > cost * (1 + 1e-7) + 1e-12
            if bool(worse.any()):  # roll those frames back (kinematics is per frame: no FK)
                w4 = worse[:, None, None, None]
                state.rotmats = torch.where(w4, prev_rot, state.rotmats)
                state.global_rotmats = torch.where(w4, prev_glob, state.global_rotmats)
                state.joints = torch.where(worse[:, None, None], prev_joints, state.joints)
                state.transl = torch.where(worse[:, None], prev_tr, state.transl)
                r_new, e_new = self.residuals(state)
                cost_new = self.frame_costs(r_new, e_new, state)
            self.mu = torch.where(worse, self.mu * 10, (self.mu / 3).clamp_min(1e-9))
            done = it
            old_total, new_total = float(cost.sum()), float(cost_new.sum())
            r, e, cost = r_new, e_new, cost_new
            reshaped = bool(between_iterations and between_iterations(it, state))
            if reshaped:  # the shape changed the problem: re-evaluate, and do not stop now
                r, e = self.residuals(state)
                cost = self.frame_costs(r, e, state)
            if on_iteration:
                on_iteration(it, state, r, e)
            if not reshaped and not bool(worse.all()) and old_total - new_total <= tolerance * old_total:
                break
        return done
