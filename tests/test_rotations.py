import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.spatial.transform import Rotation as R

from stylepred_jax import rotations as rt

ORDERS = ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"]


def _rotvecs(n=500, seed=0):
  rng = np.random.default_rng(seed)
  v = rng.normal(size=(n, 3))
  v[:4] = 0.0                                   # zero angle
  v[4:8] *= 1e-9                                # tiny angles
  k = min(40, n)
  u = v[8:k] / np.linalg.norm(v[8:k], axis=1, keepdims=True)
  v[8:k] = u * (np.pi - rng.uniform(0, 1e-3, (k - 8, 1)))   # near pi
  return v


def test_expmap_to_rotmat_matches_scipy():
  v = _rotvecs()
  got = np.asarray(rt.expmap_to_rotmat(jnp.asarray(v, jnp.float32)))
  np.testing.assert_allclose(got, R.from_rotvec(v).as_matrix(), atol=2e-6)


def test_vectorised_over_leading_shape():
  v = _rotvecs(24).reshape(2, 3, 4, 3)
  assert rt.expmap_to_rotmat(v).shape == (2, 3, 4, 3, 3)
  assert rt.rotmat_to_quat(rt.expmap_to_rotmat(v)).shape == (2, 3, 4, 4)
  assert rt.expmap_to_euler_martinez(v).shape == (2, 3, 4, 3)


def test_quaternions_match_scipy_including_near_pi():
  m = R.from_rotvec(_rotvecs()).as_matrix()
  q = np.asarray(rt.rotmat_to_quat(jnp.asarray(m, jnp.float32)))
  ref = R.from_matrix(m).as_quat(scalar_first=True)
  ref = ref * np.where(ref[:, :1] < 0, -1, 1)
  # q and -q are the same rotation; at exactly pi w = 0 and the sign is free.
  err = np.minimum(np.abs(q - ref).max(1), np.abs(q + ref).max(1))
  assert err.max() < 2e-6
  np.testing.assert_allclose(np.asarray(rt.quat_to_rotmat(q)), m, atol=2e-6)


def test_expmap_roundtrip_and_quat_paths():
  v = _rotvecs()
  m = R.from_rotvec(v).as_matrix()
  back = np.asarray(rt.rotmat_to_expmap(jnp.asarray(m, jnp.float32)))
  np.testing.assert_allclose(R.from_rotvec(back).as_matrix(), m, atol=3e-6)
  q = np.asarray(rt.expmap_to_quat(jnp.asarray(v, jnp.float32)))
  np.testing.assert_allclose(np.abs(np.sum(q * R.from_rotvec(v).as_quat(scalar_first=True), 1)),
                             1.0, atol=1e-6)
  small = v[:8]
  np.testing.assert_allclose(np.asarray(rt.quat_to_expmap(rt.expmap_to_quat(small))), small, atol=1e-9)


def test_martinez_euler_matches_scipy_transposed_xyz():
  m = R.from_rotvec(_rotvecs()[40:]).as_matrix()
  got = np.asarray(rt.rotmat_to_euler_martinez(jnp.asarray(m, jnp.float32)))
  ref = R.from_matrix(np.transpose(m, (0, 2, 1))).as_euler("xyz")
  np.testing.assert_allclose(got, ref, atol=5e-6)


def test_martinez_euler_gimbal_case_is_finite_and_consistent():
  # R[0,2] = 1 and -1 exactly: rotation of -+pi/2 about y.
  for e2 in (-np.pi / 2, np.pi / 2):
    m = R.from_euler("xyz", [0.3, e2, 0.0]).as_matrix().T
    m[0, 2] = np.round(m[0, 2])
    e = np.asarray(rt.rotmat_to_euler_martinez(jnp.asarray(m, jnp.float32)))
    assert np.all(np.isfinite(e))
    assert e[2] == 0.0 and abs(abs(e[1]) - np.pi / 2) < 1e-6


@pytest.mark.parametrize("order", ORDERS)
def test_euler_orders_match_scipy_intrinsic(order):
  rng = np.random.default_rng(1)
  ang = rng.uniform(-np.pi, np.pi, (200, 3))
  ang[:, 1] = rng.uniform(-1.4, 1.4, 200)
  m = np.asarray(rt.euler_to_rotmat(jnp.asarray(ang, jnp.float32), order))
  np.testing.assert_allclose(m, R.from_euler(order, ang).as_matrix(), atol=2e-6)
  back = np.asarray(rt.rotmat_to_euler(jnp.asarray(m), order))
  np.testing.assert_allclose(R.from_euler(order, back).as_matrix(), m, atol=1e-5)


def test_slerp_matches_scipy():
  from scipy.spatial.transform import Slerp
  a, b = R.random(random_state=3), R.random(random_state=4)
  ts = np.linspace(0, 1, 11)
  ref = Slerp([0, 1], R.concatenate([a, b]))(ts).as_matrix()
  qa, qb = a.as_quat(scalar_first=True), b.as_quat(scalar_first=True)
  q = rt.quat_slerp(np.repeat(qa[None], 11, 0), np.repeat(qb[None], 11, 0), ts)
  np.testing.assert_allclose(np.asarray(rt.quat_to_rotmat(q)), ref, atol=2e-6)


def test_gradients_are_finite_at_zero_angle():
  f = lambda v: jnp.sum(rt.expmap_to_rotmat(v)) + jnp.sum(rt.expmap_to_quat(v))
  g = jax.grad(f)(jnp.zeros(3))
  assert np.all(np.isfinite(np.asarray(g)))
  g2 = jax.grad(lambda q: jnp.sum(rt.quat_to_expmap(q)))(jnp.array([1.0, 0, 0, 0]))
  assert np.all(np.isfinite(np.asarray(g2)))


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-3.1, 3.1), min_size=3, max_size=3))
def test_hypothesis_rotvec_roundtrip(v):
  v = np.asarray(v)
  m = np.asarray(rt.expmap_to_rotmat(jnp.asarray(v, jnp.float32)))
  np.testing.assert_allclose(m, R.from_rotvec(v).as_matrix(), atol=3e-6)
  np.testing.assert_allclose(R.from_rotvec(np.asarray(rt.rotmat_to_expmap(m))).as_matrix(), m, atol=3e-6)


def test_numpy_inputs_stay_float64_numpy():
  v = _rotvecs(200, seed=5)
  m = rt.expmap_to_rotmat(v)
  assert isinstance(m, np.ndarray) and m.dtype == np.float64
  np.testing.assert_allclose(m, R.from_rotvec(v).as_matrix(), atol=1e-12)
  np.testing.assert_allclose(R.from_rotvec(rt.rotmat_to_expmap(m)).as_matrix(), m, atol=1e-12)
  ang = np.random.default_rng(0).uniform(-1, 1, (50, 3))
  np.testing.assert_allclose(rt.euler_to_rotmat(ang, "ZXY"), R.from_euler("ZXY", ang).as_matrix(),
                             atol=1e-12)


def _unwrap_plain(r):
  """`rotations.unwrap_expmap` written frame by frame, as it was first: the reference for
  the vectorised form (every quantity per frame, `np.linalg.norm`)."""
  r = np.array(r, dtype=np.float64, copy=True)
  for t in range(1, len(r)):
    prev, cur = r[t - 1], r[t]
    theta = np.linalg.norm(cur, axis=-1, keepdims=True)
    pn = np.linalg.norm(prev, axis=-1, keepdims=True)
    axis = np.where(theta > 1e-8, cur / np.maximum(theta, 1e-12), prev / np.maximum(pn, 1e-12))
    k0 = np.round((np.sum(prev * axis, axis=-1, keepdims=True) - theta) / (2.0 * np.pi))
    best, best_d = cur, np.linalg.norm(cur - prev, axis=-1, keepdims=True)
    for dk in (-1.0, 0.0, 1.0):
      cand = (theta + 2.0 * np.pi * (k0 + dk)) * axis
      d = np.linalg.norm(cand - prev, axis=-1, keepdims=True)
      better = d < best_d - 1e-12
      best, best_d = np.where(better, cand, best), np.where(better, d, best_d)
    r[t] = best
  return r


@pytest.mark.parametrize("shape", [(60, 3), (60, 5, 3), (40, 2, 4, 3)])
def test_unwrap_expmap_equals_the_frame_by_frame_form(shape):
  """Spinning joints (angles past pi, wrapped as `quat_to_expmap` gives them), zero and tiny
  angles, and noise: the same bits as the reference, and continuous where it wraps."""
  rng = np.random.default_rng(len(shape))
  t = np.arange(shape[0], dtype=np.float64)
  axis = rng.normal(size=shape[1:])
  axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
  spin = rng.uniform(0.1, 0.5, shape[1:-1] + (1,)) * t.reshape((-1,) + (1,) * (len(shape) - 1))
  quats = rt.expmap_to_quat(spin * axis + 0.02 * rng.normal(size=shape))
  r = rt.quat_to_expmap(quats)
  r[5] = 0.0
  r[9] *= 1e-10
  got = rt.unwrap_expmap(r)
  assert np.array_equal(got.view(np.uint64), _unwrap_plain(r).view(np.uint64))
  assert np.abs(got - r).max() > 1.0                            # it did unwrap
  assert np.linalg.norm(np.diff(got[10:], axis=0), axis=-1).max() < 1.0
