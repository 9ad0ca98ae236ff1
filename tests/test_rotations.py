"""Property tests of motionscope.engine.rotations: conversions round-trip, the SO(3) maps are
right (and differentiable) at 0 and near pi, geodesic angles, and Kabsch never reflects."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from motionscope.engine import rotations as rot

# per test, not a global profile: other test files keep their own hypothesis settings
properties = settings(max_examples=60, deadline=None)

f64 = torch.float64
finite = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)


@st.composite
def unit_axes(draw):
    v = np.array([draw(finite), draw(finite), draw(finite)])
    if np.linalg.norm(v) < 1e-3:
        v = np.array([0.0, 0.0, 1.0])
    return torch.as_tensor(v / np.linalg.norm(v), dtype=f64)


@st.composite
def rotvecs(draw, lo=0.0, hi=math.pi - 1e-3):
    return draw(unit_axes()) * draw(st.floats(lo, hi))


def skew(v: torch.Tensor) -> torch.Tensor:
    x, y, z = v.unbind(-1)
    o = torch.zeros_like(x)
    return torch.stack([o, -z, y, z, o, -x, -y, x, o], -1).reshape(*v.shape[:-1], 3, 3)


def random_rotations(n: int, seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return rot.axis_angle_to_matrix(torch.randn(n, 3, generator=g, dtype=f64))


# ---------------------------------------------------------------------------- round trips
@properties
@given(rotvecs())
def test_axis_angle_matrix_round_trip(r):
    m = rot.axis_angle_to_matrix(r)
    assert torch.allclose(m @ m.T, torch.eye(3, dtype=f64), atol=1e-12)
    assert torch.det(m) == pytest.approx(1.0, abs=1e-12)
    assert torch.allclose(rot.matrix_to_axis_angle(m), r, atol=1e-9)


@properties
@given(rotvecs(hi=math.pi))
def test_matrix_6d_round_trip(r):
    m = rot.axis_angle_to_matrix(r)
    d6 = rot.matrix_to_6d(m)
    assert d6.shape == (6,)
    assert torch.allclose(rot.rotation_6d_to_matrix(d6), m, atol=1e-12)


@properties
@given(st.lists(st.floats(-3, 3), min_size=6, max_size=6))
def test_any_6d_vector_gives_a_rotation(values):
    d6 = torch.tensor(values, dtype=f64)
    cols = d6.reshape(3, 2)
    if torch.linalg.matrix_rank(cols, tol=1e-3) < 2:  # Gram-Schmidt needs two independent columns
        return
    m = rot.rotation_6d_to_matrix(d6)
    assert torch.allclose(m @ m.T, torch.eye(3, dtype=f64), atol=1e-9)
    assert torch.det(m) == pytest.approx(1.0, abs=1e-9)
    # the first column keeps the direction of the first input column
    c0 = cols[:, 0] / cols[:, 0].norm()
    assert torch.allclose(m[:, 0], c0, atol=1e-9)


@properties
@given(rotvecs())
def test_quaternion_round_trips(r):
    q = rot.axis_angle_to_quaternion(r)
    assert q.norm() == pytest.approx(1.0, abs=1e-12)
    assert q[3] >= -1e-12  # angle in [0, pi] means w >= 0 (x, y, z, w order)
    assert torch.allclose(rot.quaternion_to_axis_angle(q), r, atol=1e-9)
    m = rot.axis_angle_to_matrix(r)
    assert torch.allclose(rot.quaternion_to_matrix(q), m, atol=1e-12)
    q2 = rot.matrix_to_quaternion(m)
    assert torch.allclose(q2, q, atol=1e-9) or torch.allclose(q2, -q, atol=1e-9)


def test_quaternion_order_is_xyzw():
    q = rot.axis_angle_to_quaternion(torch.tensor([0.0, 0.0, math.pi / 2], dtype=f64))
    s = math.sqrt(0.5)
    assert torch.allclose(q, torch.tensor([0.0, 0.0, s, s], dtype=f64), atol=1e-12)


# ---------------------------------------------------------------------------- exp/log at 0 and pi
@properties
@given(unit_axes(), st.floats(0.0, 1e-6))
def test_exp_log_near_zero(axis, angle):
    r = axis * angle
    m = rot.axis_angle_to_matrix(r)
    assert torch.allclose(m, torch.eye(3, dtype=f64) + skew(r), atol=1e-12)  # first order
    assert torch.allclose(rot.matrix_to_axis_angle(m), r, atol=1e-12)


@properties
@given(unit_axes(), st.floats(math.pi - 1e-4, math.pi))
def test_exp_log_near_pi(axis, angle):
    r = axis * angle
    m = rot.axis_angle_to_matrix(r)
    back = rot.matrix_to_axis_angle(m)
    assert back.norm() == pytest.approx(angle, abs=1e-7)
    # at pi, r and -r are the same rotation; either way exp(log(R)) == R
    assert torch.allclose(rot.axis_angle_to_matrix(back), m, atol=1e-9)
    assert torch.allclose(back, r, atol=1e-6) or torch.allclose(back, -r, atol=1e-6)


def test_exp_map_gradient_at_zero_is_the_skew_generator():
    """d exp(r) / d r_i at r = 0 is the generator G_i = skew(e_i): a zero-initialised pose moves."""
    jac = torch.autograd.functional.jacobian(rot.axis_angle_to_matrix, torch.zeros(3, dtype=f64))
    for i in range(3):
        e = torch.zeros(3, dtype=f64)
        e[i] = 1.0
        assert torch.allclose(jac[..., i], skew(e), atol=1e-12)
    # and in float32, through a batched call, as the optimisers use it
    r = torch.zeros(4, 3, requires_grad=True)
    (rot.axis_angle_to_matrix(r) * torch.arange(9.0).reshape(3, 3)).sum().backward()
    assert torch.all(r.grad.abs().sum(-1) > 0)


@pytest.mark.parametrize("angle", [0.0, 1e-8, 1.0, math.pi - 1e-3])
def test_log_map_is_differentiable(angle):
    r = torch.tensor([0.3, -0.5, 0.8], dtype=f64)
    r = r / r.norm() * angle
    jac = torch.autograd.functional.jacobian(lambda v: rot.matrix_to_axis_angle(rot.axis_angle_to_matrix(v)), r)
    assert torch.all(torch.isfinite(jac))
    assert torch.allclose(jac, torch.eye(3, dtype=f64), atol=1e-5)  # log(exp(r)) = r


# ---------------------------------------------------------------------------- geodesic angle
@properties
@given(rotvecs(hi=math.pi), rotvecs(hi=math.pi))
def test_geodesic_angle(r1, r2):
    m1 = rot.axis_angle_to_matrix(r1)
    m2 = m1 @ rot.axis_angle_to_matrix(r2)  # relative rotation of angle |r2|
    angle = rot.geodesic_angle(m1, m2)
    assert float(angle) == pytest.approx(float(r2.norm()), abs=1e-6)
    assert float(rot.geodesic_angle(m2, m1)) == pytest.approx(float(angle), abs=1e-9)
    assert float(rot.geodesic_angle(m1, m1)) == pytest.approx(0.0, abs=1e-6)


# ---------------------------------------------------------------------------- kabsch
@properties
@given(rotvecs(hi=math.pi), st.integers(0, 10_000), st.integers(3, 30))
def test_kabsch_recovers_a_rigid_transform(r, seed, n):
    g = torch.Generator().manual_seed(seed)
    src = torch.randn(n, 3, generator=g, dtype=f64)
    t = torch.randn(3, generator=g, dtype=f64) * 2
    m = rot.axis_angle_to_matrix(r)
    dst = src @ m.T + t
    est_r, est_t = rot.kabsch(src, dst)
    assert torch.allclose(est_r, m, atol=1e-8)
    assert torch.allclose(est_t, t, atol=1e-8)


@properties
@given(st.integers(0, 10_000), st.integers(3, 20))
def test_kabsch_never_returns_a_reflection(seed, n):
    g = torch.Generator().manual_seed(seed)
    src = torch.randn(n, 3, generator=g, dtype=f64)
    mirrored = src * torch.tensor([-1.0, 1.0, 1.0], dtype=f64)  # best fit would be a reflection
    est_r, _ = rot.kabsch(src, mirrored)
    assert torch.det(est_r) == pytest.approx(1.0, abs=1e-9)
    assert torch.allclose(est_r @ est_r.T, torch.eye(3, dtype=f64), atol=1e-9)


def test_kabsch_weights_ignore_outliers():
    g = torch.Generator().manual_seed(0)
    src = torch.randn(10, 3, generator=g, dtype=f64)
    m = random_rotations(1, 1)[0]
    dst = src @ m.T
    dst[0] += 5.0  # an outlier with zero weight must not matter
    w = torch.ones(10, dtype=f64)
    w[0] = 0.0
    est_r, est_t = rot.kabsch(src, dst, weights=w)
    assert torch.allclose(est_r, m, atol=1e-8) and torch.allclose(est_t, torch.zeros(3, dtype=f64), atol=1e-8)


# ---------------------------------------------------------------------------- batching
def test_everything_is_batched_over_leading_dims():
    r = torch.randn(2, 5, 3, generator=torch.Generator().manual_seed(0), dtype=f64)
    m = rot.axis_angle_to_matrix(r)
    assert m.shape == (2, 5, 3, 3)
    assert rot.matrix_to_axis_angle(m).shape == (2, 5, 3)
    assert rot.matrix_to_6d(m).shape == (2, 5, 6)
    assert rot.rotation_6d_to_matrix(rot.matrix_to_6d(m)).shape == (2, 5, 3, 3)
    assert rot.axis_angle_to_quaternion(r).shape == (2, 5, 4)
    assert rot.quaternion_to_axis_angle(rot.axis_angle_to_quaternion(r)).shape == (2, 5, 3)
    assert rot.matrix_to_quaternion(m).shape == (2, 5, 4)
    assert rot.quaternion_to_matrix(rot.matrix_to_quaternion(m)).shape == (2, 5, 3, 3)
    assert rot.geodesic_angle(m, m).shape == (2, 5)
    # batched results equal one-at-a-time results
    for i in range(2):
        for j in range(5):
            assert torch.allclose(m[i, j], rot.axis_angle_to_matrix(r[i, j]), atol=1e-14)
    src = torch.randn(4, 7, 3, generator=torch.Generator().manual_seed(1), dtype=f64)
    rs = random_rotations(4, 2)
    ts = torch.randn(4, 3, generator=torch.Generator().manual_seed(3), dtype=f64)
    est_r, est_t = rot.kabsch(src, src @ rs.transpose(-1, -2) + ts[:, None])
    assert est_r.shape == (4, 3, 3) and est_t.shape == (4, 3)
    assert torch.allclose(est_r, rs, atol=1e-8) and torch.allclose(est_t, ts, atol=1e-8)
