"""The 3D protocol and siMLPe: kinematics vs a scipy oracle, window rule vs a loop, the
weight loader, and the authors' released weights reproducing their numbers."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from stylepred_jax import metrics
from stylepred_jax.data import h36m
from stylepred_jax.errors import ConfigError
from stylepred_jax.evaluation import mpjpe as mpjpe_protocol
from stylepred_jax.models import simlpe
from stylepred_jax.rollout import make_predict_fn

from conftest import SHARED_DATA

# The released weights lie beside the data (`STYLEPRED_SHARED_DATA` moves both).
WEIGHTS = SHARED_DATA.parent / "weights" / "simlpe" / "h36m_model_40000.npz"


def _oracle_positions(frame99: np.ndarray) -> np.ndarray:
  """The row-vector recursion written out with scipy rotation vectors (root zeroed)."""
  glob = [np.eye(3)]
  pos = [np.zeros(3)]
  for j in range(1, 32):
    local = Rotation.from_rotvec(frame99[3 + 3 * j:6 + 3 * j]).as_matrix()
    p = h36m.PARENTS[j]
    pos.append(np.asarray(h36m.OFFSETS_MM[j]) @ glob[p] + pos[p])
    glob.append(local @ glob[p])
  return np.stack(pos)


def test_kinematics_match_a_scipy_oracle():
  rng = np.random.default_rng(0)
  frames = rng.normal(0, 0.8, size=(5, 102))
  frames[:, :6] = rng.normal(0, 100, size=(5, 6))       # translation and root rotation: ignored
  got = np.asarray(h36m.joint_positions_mm(frames))
  want = np.stack([_oracle_positions(f) for f in frames])
  np.testing.assert_allclose(got, want, atol=1e-6)
  got32 = np.asarray(h36m.joint_positions_mm(jnp.asarray(frames, jnp.float32)))
  np.testing.assert_allclose(got32, want, atol=2e-2)    # the jax path, float32


def test_window_rule_matches_a_loop():
  for n1, n2 in ((1200, 900), (520, 2000)):
    rng = np.random.RandomState(1234567890)
    want = []
    for _ in range(128):
      want.append((1, rng.randint(16, n1 - 150)))
      want.append((2, rng.randint(16, n2 - 150)))
    assert mpjpe_protocol.start_indices(n1, n2) == want


def test_mpjpe_fills_the_skeleton_as_the_protocol_says():
  rng = np.random.default_rng(1)
  gt = rng.normal(size=(3, 4, 32, 3))
  gt[..., list(metrics.DUPLICATES), :] = gt[..., list(metrics.TWINS), :]   # as kinematics give them
  pred = gt.copy()
  pred[..., [0, 1, 6, 11], :] += 100.0       # not predicted: replaced by the ground truth
  pred[..., list(metrics.DUPLICATES), :] += 100.0   # duplicates: copied from their twins
  np.testing.assert_allclose(metrics.mpjpe(pred, gt), 0.0, atol=1e-12)
  moved = gt.copy()
  moved[..., 13, :] += np.array([3.0, 4.0, 0.0])    # joint 13 and its two copies move by 5 mm
  np.testing.assert_allclose(metrics.mpjpe(moved, gt), 3 * 5.0 / 32)


def test_dct_is_orthonormal():
  d = simlpe.dct_matrix(50)
  np.testing.assert_allclose(d @ d.T, np.eye(50), atol=1e-12)


def test_weight_loader_round_trip_and_errors(tmp_path):
  model = simlpe.SiMLPe(num_layers=3)
  x = jax.random.normal(jax.random.PRNGKey(0), (2, 50, 66))
  params = model.init(jax.random.PRNGKey(1), x)["params"]
  params = jax.tree_util.tree_map(lambda a: a + 0.01 * jax.random.normal(jax.random.PRNGKey(2), a.shape),
                                  params)
  sd = simlpe.state_dict_from_params(params)
  path = tmp_path / "w.npz"
  np.savez(path, **sd)
  loaded = simlpe.load_released(str(path), model)
  np.testing.assert_array_equal(np.asarray(model.apply({"params": loaded}, x)["pred"]),
                                np.asarray(model.apply({"params": params}, x)["pred"]))
  bad = dict(sd)
  del bad["motion_fc_in.bias"]
  bad["motion_fc_out.weight"] = bad["motion_fc_out.weight"][:, :3]
  bad["extra.thing"] = np.zeros(2)
  np.savez(tmp_path / "bad.npz", **bad)
  with pytest.raises(ConfigError) as e:
    simlpe.load_released(str(tmp_path / "bad.npz"), model)
  msg = str(e.value)
  assert "missing array 'motion_fc_in.bias'" in msg and "extra array 'extra.thing'" in msg
  assert "'motion_fc_out.weight' has shape (66, 3), expected (66, 66)" in msg
  with pytest.raises(ConfigError, match="file not found"):
    simlpe.load_released(str(tmp_path / "nope.npz"), model)


def test_chunk_rollout_equals_calls_by_hand():
  model = simlpe.SiMLPe(num_layers=2)
  x = jax.random.normal(jax.random.PRNGKey(0), (3, 50, 66))
  params = model.init(jax.random.PRNGKey(1), x)["params"]
  params = jax.tree_util.tree_map(lambda a: a + 0.05, params)
  got = np.asarray(make_predict_fn(model)(params, x, 25))
  w, outs = x, []
  for _ in range(3):
    y = model.apply({"params": params}, w)["pred"]
    outs.append(y)
    w = jnp.concatenate([w[:, 10:], y], 1)
  np.testing.assert_allclose(got, np.concatenate(outs, 1)[:, :25], rtol=1e-4, atol=2e-5)


@pytest.mark.data
def test_released_weights_reproduce_the_authors_walking_numbers(h36m_root, h36m_cache):
  if not WEIGHTS.is_file():
    pytest.skip(f"{WEIGHTS} not found (the released siMLPe weights)")
  w = h36m.srnn_test_windows(h36m_root, "walking", num=256, cache_dir=h36m_cache)
  gt = np.asarray(h36m.joint_positions_mm(w[:, 50:].astype(np.float64)))
  model = simlpe.SiMLPe()
  params = simlpe.load_released(str(WEIGHTS), model)
  pred = np.asarray(make_predict_fn(model)(params, jnp.asarray(h36m.positions_m(w[:, :50])), 25))
  pred32 = metrics.fill_skeleton(pred.astype(np.float64).reshape(256, 25, 22, 3) * 1000.0, gt)
  err = metrics.mpjpe(pred32, gt).mean(0)[[1, 3, 7, 9, 13, 24]]
  np.testing.assert_allclose(err, [9.7, 19.2, 34.2, 39.8, 48.0, 56.1], atol=0.15)


def _oracle_simlpe_mpjpe(w, z):
  """The authors' test pipeline, written out here in float64 numpy from their description
  (their loader's zeroing, Rodrigues with its 1e-7, their row-vector loop that skips the
  root's children, the release's forward pass, 10-frame chunks, the joint filling)."""
  parent = np.asarray(h36m.PARENTS)
  off = np.asarray(h36m.OFFSETS_MM)
  p = w[..., :99].reshape(*w.shape[:-1], 33, 3).copy()
  p[..., :2, :] = 0
  r = p[..., 1:, :]
  th = np.linalg.norm(r, axis=-1, keepdims=True)
  k = r / (th + 1e-7)
  kk = np.zeros(r.shape[:-1] + (3, 3))
  kk[..., 0, 1], kk[..., 0, 2], kk[..., 1, 2] = -k[..., 2], k[..., 1], -k[..., 0]
  kk = kk - np.swapaxes(kk, -1, -2)
  rot = np.eye(3) + np.sin(th)[..., None] * kk + (1 - np.cos(th))[..., None] * kk @ kk
  pos = np.broadcast_to(off, rot.shape[:-2] + (3,)).copy()
  for i in range(1, 32):
    if parent[i] > 0:
      rot[..., i, :, :] = rot[..., i, :, :] @ rot[..., parent[i], :, :]
      pos[..., i, :] = np.einsum("k,...kl->...l", off[i], rot[..., parent[i], :, :]) + pos[..., parent[i], :]
  pos = pos / 1000.0
  used = list(metrics.PREDICTED)
  x, gt = pos[:, :50, used].reshape(len(w), 50, 66), pos[:, 50:]
  d = simlpe.dct_matrix(50)
  outs = []
  for _ in range(3):
    f = np.swapaxes((d @ x) @ z["motion_fc_in.weight"].T + z["motion_fc_in.bias"], 1, 2)
    for j in range(48):
      q = f"motion_transformer.transformer.{j}."
      y = f @ z[q + "fc0.fc.weight"].T + z[q + "fc0.fc.bias"]
      mu, var = y.mean(1, keepdims=True), y.var(1, keepdims=True)
      f = f + (y - mu) / np.sqrt(var + 1e-5) * z[q + "norm0.alpha"] + z[q + "norm0.beta"]
    o = (d.T @ (np.swapaxes(f, 1, 2) @ z["motion_fc_out.weight"].T + z["motion_fc_out.bias"]))[:, :10]
    o = o + x[:, -1:]
    outs.append(o)
    x = np.concatenate([x[:, 10:], o], 1)
  full = gt.copy()
  full[:, :, used] = np.concatenate(outs, 1)[:, :25].reshape(len(w), 25, 22, 3)
  full[:, :, list(metrics.DUPLICATES)] = full[:, :, list(metrics.TWINS)]
  return np.linalg.norm((full - gt) * 1000, axis=-1).mean(-1).mean(0)


@pytest.mark.data
@pytest.mark.parametrize("action", ["eating", "smoking"])
def test_released_weights_match_a_transcription_of_the_authors_test(h36m_root, h36m_cache, action):
  if not WEIGHTS.is_file():
    pytest.skip(f"{WEIGHTS} not found (the released siMLPe weights)")
  w = h36m.srnn_test_windows(h36m_root, action, num=256, cache_dir=h36m_cache).astype(np.float64)
  z = {k: v.astype(np.float64) for k, v in np.load(WEIGHTS).items()}
  want = _oracle_simlpe_mpjpe(w, z)
  gt = np.asarray(h36m.joint_positions_mm(w[:, 50:]))
  model = simlpe.SiMLPe()
  params = simlpe.load_released(str(WEIGHTS), model)
  pred = np.asarray(make_predict_fn(model)(params, jnp.asarray(h36m.positions_m(w[:, :50])), 25))
  got = metrics.mpjpe(metrics.fill_skeleton(pred.astype(np.float64).reshape(256, 25, 22, 3) * 1000.0, gt),
                      gt).mean(0)
  np.testing.assert_allclose(got, want, atol=0.01)
