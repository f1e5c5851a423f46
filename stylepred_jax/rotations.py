"""Rotation conversions in `jax.numpy`, vectorised over any leading shape.

Conventions (all tested against `scipy.spatial.transform.Rotation`):
  * exp-map: a rotation vector `r = theta * axis` (Martinez et al. 2017; docs/data.md).
  * rotation matrices act on column vectors (active rotation, Rodrigues).
  * quaternions are scalar-first `(w, x, y, z)`.
  * `rotmat_to_euler_martinez` is the Euler convention of the field's H3.6M
    protocol (docs/protocols.md): `E2 = -asin(R[0,2])`, `E1 = atan2(R[1,2], R[2,2])`,
    `E3 = atan2(R[0,1], R[0,0])`, with the gimbal case handled as in the
    released evaluation code.
  * `euler_to_rotmat(angles, order)` composes intrinsic rotations in the order
    named, the BVH meaning of a channel list: order "ZXY" is `Rz @ Rx @ Ry`.

Functions take numpy or jax arrays and compute in the same library (numpy
inputs keep float64, e.g. for BVH forward kinematics); every function is safe at zero angle (Taylor branches, no NaN gradients) and
near pi (matrix -> quaternion by the largest-pivot method).
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

Array = jnp.ndarray

_SMALL = 1e-6


def _ns(*xs):
  """jax.numpy for jax arrays and tracers, numpy otherwise (float64 stays float64)."""
  return jnp if any(isinstance(x, jax.Array) for x in xs) else np


def _skew(v: Array) -> Array:
  xp = _ns(v)
  x, y, z = v[..., 0], v[..., 1], v[..., 2]
  o = xp.zeros_like(x)
  return xp.stack([
      xp.stack([o, -z, y], -1),
      xp.stack([z, o, -x], -1),
      xp.stack([-y, x, o], -1),
  ], -2)


def expmap_to_rotmat(r: Array) -> Array:
  """Rodrigues' formula: (..., 3) rotation vectors -> (..., 3, 3) matrices."""
  xp = _ns(r)
  r = xp.asarray(r)
  theta2 = xp.sum(r * r, axis=-1)
  small = theta2 < _SMALL**2
  safe2 = xp.where(small, 1.0, theta2)
  theta = xp.sqrt(safe2)
  # a = sin(t)/t, b = (1 - cos t)/t^2, with Taylor series at t -> 0.
  a = xp.where(small, 1.0 - theta2 / 6.0, xp.sin(theta) / theta)
  b = xp.where(small, 0.5 - theta2 / 24.0, (1.0 - xp.cos(theta)) / safe2)
  k = _skew(r)
  eye = xp.eye(3, dtype=r.dtype)
  return eye + a[..., None, None] * k + b[..., None, None] * (k @ k)


def quat_to_rotmat(q: Array) -> Array:
  """Unit quaternions (w, x, y, z) (..., 4) -> rotation matrices (..., 3, 3)."""
  xp = _ns(q)
  q = xp.asarray(q)
  q = q / xp.linalg.norm(q, axis=-1, keepdims=True)
  w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
  return xp.stack([
      xp.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
      xp.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
      xp.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
  ], -2)


def rotmat_to_quat(m: Array) -> Array:
  """Rotation matrices (..., 3, 3) -> unit quaternions (..., 4), w >= 0.

  Largest-pivot (Shepperd) method: all four candidate solutions are formed and
  the best-conditioned one is selected, so angles near pi are exact.
  """
  xp = _ns(m)
  m = xp.asarray(m)
  m00, m01, m02 = m[..., 0, 0], m[..., 0, 1], m[..., 0, 2]
  m10, m11, m12 = m[..., 1, 0], m[..., 1, 1], m[..., 1, 2]
  m20, m21, m22 = m[..., 2, 0], m[..., 2, 1], m[..., 2, 2]
  tr = m00 + m11 + m22
  cands = xp.stack([
      xp.stack([1 + tr, m21 - m12, m02 - m20, m10 - m01], -1),
      xp.stack([m21 - m12, 1 + m00 - m11 - m22, m01 + m10, m02 + m20], -1),
      xp.stack([m02 - m20, m01 + m10, 1 - m00 + m11 - m22, m12 + m21], -1),
      xp.stack([m10 - m01, m02 + m20, m12 + m21, 1 - m00 - m11 + m22], -1),
  ], -2)  # (..., 4, 4): row i is 4*q_i*q
  pivots = xp.stack([1 + tr, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22,
                      1 - m00 - m11 + m22], -1)
  best = xp.argmax(pivots, axis=-1)
  q = xp.take_along_axis(cands, best[..., None, None], axis=-2)[..., 0, :]
  q = q / xp.linalg.norm(q, axis=-1, keepdims=True)
  return xp.where(q[..., :1] < 0, -q, q)


def quat_to_expmap(q: Array) -> Array:
  """Unit quaternions (..., 4) -> rotation vectors (..., 3), angle in [0, pi].

  q and -q give the same vector; for continuous tracks use `unwrap_expmap`.
  """
  xp = _ns(q)
  q = xp.asarray(q)
  q = xp.where(q[..., :1] < 0, -q, q)
  w, v = q[..., 0], q[..., 1:]
  n2 = xp.sum(v * v, axis=-1)
  small = n2 < _SMALL**2
  n = xp.sqrt(xp.where(small, 1.0, n2))
  wsafe = xp.where(xp.abs(w) < _SMALL, _SMALL, w)
  # angle / sin(angle/2) with the Taylor limit 2/w (1 - n^2 / 3w^2) at n -> 0.
  scale = xp.where(small, 2.0 / wsafe * (1.0 - n2 / (3.0 * wsafe**2)),
                   2.0 * xp.arctan2(n, w) / n)
  return v * scale[..., None]


def expmap_to_quat(r: Array) -> Array:
  """Rotation vectors (..., 3) -> unit quaternions (..., 4), w >= 0 for |r| <= pi."""
  xp = _ns(r)
  r = xp.asarray(r)
  theta2 = xp.sum(r * r, axis=-1)
  small = theta2 < _SMALL**2
  theta = xp.sqrt(xp.where(small, 1.0, theta2))
  half_sinc = xp.where(small, 0.5 - theta2 / 48.0, xp.sin(theta / 2) / theta)
  w = xp.where(small, 1.0 - theta2 / 8.0, xp.cos(theta / 2))
  return xp.concatenate([w[..., None], r * half_sinc[..., None]], axis=-1)


def rotmat_to_expmap(m: Array) -> Array:
  """Rotation matrices (..., 3, 3) -> rotation vectors (..., 3), angle in [0, pi]."""
  return quat_to_expmap(rotmat_to_quat(m))


def rotmat_to_euler_martinez(m: Array) -> Array:
  """Martinez et al. `rotmat2euler` (docs/protocols.md), vectorised: (..., 3, 3) -> (..., 3).

  Equals `Rotation.from_matrix(R.T).as_euler('xyz')` away from gimbal lock.
  """
  xp = _ns(m)
  m = xp.asarray(m)
  r02 = m[..., 0, 2]
  gimbal_pos = r02 >= 1.0  # R[0,2] == 1  -> E2 = -pi/2
  gimbal_neg = r02 <= -1.0  # R[0,2] == -1 -> E2 = +pi/2
  gimbal = gimbal_pos | gimbal_neg
  e2 = -xp.arcsin(xp.clip(r02, -1.0, 1.0))
  c = xp.cos(e2)
  c = xp.where(gimbal, 1.0, c)
  e1 = xp.arctan2(m[..., 1, 2] / c, m[..., 2, 2] / c)
  e3 = xp.arctan2(m[..., 0, 1] / c, m[..., 0, 0] / c)
  dlta = xp.arctan2(m[..., 0, 1], m[..., 0, 2])
  half_pi = xp.pi / 2
  e1 = xp.where(gimbal_neg, dlta, xp.where(gimbal_pos, dlta, e1))
  e2 = xp.where(gimbal_neg, half_pi, xp.where(gimbal_pos, -half_pi, e2))
  e3 = xp.where(gimbal, 0.0, e3)
  return xp.stack([e1, e2, e3], axis=-1)


def expmap_to_euler_martinez(r: Array) -> Array:
  """Exp-map (..., 3) -> Martinez Euler angles (..., 3)."""
  return rotmat_to_euler_martinez(expmap_to_rotmat(r))


def _axis_rotmat(axis: str, angle: Array) -> Array:
  xp = _ns(angle)
  c, s = xp.cos(angle), xp.sin(angle)
  o, i = xp.zeros_like(angle), xp.ones_like(angle)
  rows = {
      "X": [[i, o, o], [o, c, -s], [o, s, c]],
      "Y": [[c, o, s], [o, i, o], [-s, o, c]],
      "Z": [[c, -s, o], [s, c, o], [o, o, i]],
  }[axis]
  return xp.stack([xp.stack(r, -1) for r in rows], -2)


def euler_to_rotmat(angles: Array, order: str) -> Array:
  """Intrinsic Euler angles in radians (..., 3) in `order` (e.g. "ZXY") -> (..., 3, 3).

  `angles[..., i]` is the angle about axis `order[i]`; the matrix is the
  product `R_order[0] @ R_order[1] @ R_order[2]` (the BVH channel meaning).
  """
  order = order.upper()
  if len(order) != 3 or set(order) != {"X", "Y", "Z"}:
    raise ValueError(f"rotation order must be a permutation of 'XYZ', got {order!r}")
  xp = _ns(angles)
  angles = xp.asarray(angles)
  out = _axis_rotmat(order[0], angles[..., 0])
  for k in (1, 2):
    out = out @ _axis_rotmat(order[k], angles[..., k])
  return out


def rotmat_to_euler(m: Array, order: str) -> Array:
  """Inverse of `euler_to_rotmat` for an intrinsic `order` (..., 3, 3) -> (..., 3).

  Middle angle in [-pi/2, pi/2]; at gimbal lock the third angle is set to 0.
  """
  order = order.upper()
  if len(order) != 3 or set(order) != {"X", "Y", "Z"}:
    raise ValueError(f"rotation order must be a permutation of 'XYZ', got {order!r}")
  idx = {"X": 0, "Y": 1, "Z": 2}
  i, j, k = (idx[a] for a in order)
  # Sign of the permutation (i, j, k): +1 for cyclic orders such as XYZ.
  sign = 1.0 if (j - i) % 3 == 1 else -1.0
  xp = _ns(m)
  m = xp.asarray(m)
  s = xp.clip(sign * m[..., i, k], -1.0, 1.0)
  b = xp.arcsin(s)
  gimbal = xp.abs(s) > 1.0 - 1e-7
  a = xp.arctan2(-sign * m[..., j, k], m[..., k, k])
  c = xp.arctan2(-sign * m[..., i, j], m[..., i, i])
  # Gimbal lock: only a +/- c is determined; put it all in a.
  a_g = xp.arctan2(sign * m[..., k, j], m[..., j, j])
  a = xp.where(gimbal, a_g, a)
  c = xp.where(gimbal, 0.0, c)
  return xp.stack([a, b, c], axis=-1)


def quat_slerp(q0: Array, q1: Array, t: Array) -> Array:
  """Spherical linear interpolation of unit quaternions (..., 4) at t in [0, 1].

  Takes the short arc (q1 is flipped when `q0 . q1 < 0`); falls back to
  normalised linear interpolation when the quaternions are nearly equal.
  """
  xp = _ns(q0, q1, t)
  q0, q1, t = xp.asarray(q0), xp.asarray(q1), xp.asarray(t)
  d = xp.sum(q0 * q1, axis=-1, keepdims=True)
  q1 = xp.where(d < 0, -q1, q1)
  d = xp.abs(d)
  t = t[..., None] if t.ndim == q0.ndim - 1 else t
  near = d > 1.0 - 1e-6
  omega = xp.arccos(xp.clip(d, -1.0, 1.0))
  so = xp.where(near, 1.0, xp.sin(omega))
  w0 = xp.where(near, 1.0 - t, xp.sin((1.0 - t) * omega) / so)
  w1 = xp.where(near, t, xp.sin(t * omega) / so)
  q = w0 * q0 + w1 * q1
  return q / xp.linalg.norm(q, axis=-1, keepdims=True)


def _norm(x: np.ndarray) -> np.ndarray:
  """|x| over the last axis, kept: `np.linalg.norm(x, axis=-1, keepdims=True)`'s own
  arithmetic without its per-call checks, the same bits."""
  return np.sqrt(np.add.reduce(x * x, axis=-1, keepdims=True))


def unwrap_expmap(r: np.ndarray) -> np.ndarray:
  """Make an exp-map track continuous along axis 0 (numpy, (T, ..., 3)).

  `r` and `r + 2 pi k r/|r|` are the same rotation; frame by frame, pick
  the k that lands closest to the previous frame, so a joint that keeps
  spinning gets a growing angle instead of a 2 pi jump (docs/data.md).
  Each frame's angle and axis are computed for all frames at once (a frame
  is read before it is replaced); the choice itself runs frame by frame.
  """
  r = np.array(r, dtype=np.float64, copy=True)
  two_pi = 2.0 * np.pi
  thetas = _norm(r)
  axes = r / np.maximum(thetas, 1e-12)
  tiny = (thetas <= 1e-8).reshape(len(r), -1).any(1)
  steps = np.array([-1.0, 0.0, 1.0]).reshape((3,) + (1,) * (r.ndim - 1))
  for t in range(1, len(r)):
    prev, cur, theta, axis = r[t - 1], r[t], thetas[t], axes[t]
    if tiny[t]:                 # no axis of its own: keep the previous frame's
      axis = np.where(theta > 1e-8, axis, prev / np.maximum(_norm(prev), 1e-12))
    proj = np.sum(prev * axis, axis=-1, keepdims=True)
    k0 = np.round((proj - theta) / two_pi)
    cands = (theta + two_pi * (k0 + steps)) * axis
    dists = _norm(cands - prev)
    best, best_d = cur, _norm(cur - prev)
    for cand, d in zip(cands, dists):
      better = d < best_d - 1e-12
      best = np.where(better, cand, best)
      best_d = np.where(better, d, best_d)
    r[t] = best
  return r
