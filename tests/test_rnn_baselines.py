"""Martinez seq2seq and TP-RNN: sizes and the semantics docs/baselines.md describes."""
import jax
import jax.numpy as jnp
import numpy as np

from stylepred_jax.layout import FrameLayout
from stylepred_jax.models.rnn_baselines import TPRNN, Seq2Seq
from stylepred_jax.rollout import make_predict_fn

H36M_54 = FrameLayout(dim=54, root_pos=(0, 1, 2), root_vel=(-1, -1, -1),
                      rot_columns=tuple((3 + 3 * j, 4 + 3 * j, 5 + 3 * j) for j in range(17)),
                      joint_names=tuple(f"j{j}" for j in range(17)), scored_joints=tuple(range(1, 17)))


def _params(model, b=2, t=50, d=54, seed=0):
  x = jax.random.normal(jax.random.PRNGKey(seed), (b, t, d))
  return model.init({"params": jax.random.PRNGKey(1)}, x)["params"], x


def _count(p):
  return sum(a.size for a in jax.tree_util.tree_leaves(p))


def test_paper_size_parameter_counts():
  s2s, _ = _params(Seq2Seq(H36M_54), b=1, t=50)
  assert abs(_count(s2s) - 3.37e6) < 0.01e6          # ~3.37 M (docs/baselines.md) without one-hot
  tp, _ = _params(TPRNN(H36M_54), b=1, t=50)
  assert abs(_count(tp) - 13.39e6) < 0.01e6          # 4.42 + 8.39 + 0.58 M
  assert tp["lstm1_kernel"].shape == (2048, 4096) and tp["mlp_0"]["kernel"].shape == (2102, 256)


def test_seq2seq_is_residual_and_feeds_back_its_predictions():
  m = Seq2Seq(H36M_54, num_cond=10, hidden=32)
  p, x = _params(m, t=10)
  zero = jax.tree_util.tree_map(jnp.zeros_like, p)
  zero_out = dict(p, out_kernel=zero["out_kernel"], out_bias=zero["out_bias"])
  np.testing.assert_allclose(make_predict_fn(m)(zero_out, x, 4), jnp.repeat(x[:, -1:], 4, 1))
  preds = make_predict_fn(m)(p, x, 4)
  # Python loop over the TF1 GRU equations: the encoder reads frames 0..8, the
  # decoder's first input is frame 9, then its own outputs.
  h = jnp.zeros((2, 32))
  gru = lambda xi, h: m.apply({"params": p}, xi, h, method=m._gru)
  for t in range(9):
    h = gru(x[:, t], h)
  y, want = x[:, 9], []
  for _ in range(4):
    h = gru(y, h)
    y = y + h @ p["out_kernel"] + p["out_bias"]
    want.append(y)
  np.testing.assert_allclose(preds, jnp.stack(want, 1), rtol=1e-5, atol=1e-5)
  # TF1 GRU form: gate bias starts at 1.0, reset applied to h before the matmul.
  assert np.all(p["gates_bias"] == 1.0)


def test_tprnn_level1_phases_alternate():
  m = TPRNN(H36M_54, num_cond=6, hidden=16)
  p, x = _params(m, t=6)
  z = jnp.zeros((2, 16))
  s = {"l0": (z, z), "l1p0": (z, z), "l1p1": (z, z), "h0": z, "h1": z, "t": jnp.zeros((), jnp.int32)}
  u = jax.random.normal(jax.random.PRNGKey(3), (2, 54))
  for t in range(6):
    new = m.apply({"params": p}, s, u, method=m._update)
    changed0 = not np.allclose(new["l1p0"][1], s["l1p0"][1])
    changed1 = not np.allclose(new["l1p1"][1], s["l1p1"][1])
    assert (changed0, changed1) == ((False, True) if t % 2 == 0 else (True, False)), t
    phase = "l1p1" if t % 2 == 0 else "l1p0"
    np.testing.assert_array_equal(new["h1"], new[phase][1])
    s = new


def test_tprnn_reads_velocity_and_one_step_stale_context():
  m = TPRNN(H36M_54, num_cond=6, hidden=16)
  p, x = _params(m, t=6)
  carry = m.apply({"params": p}, x, method=m.init_carry)
  np.testing.assert_allclose(carry["u"], x[:, -1] - x[:, -2], atol=1e-6)   # u_t = x_t - x_{t-1}
  assert int(carry["t"]) == 5
  pred, new, _ = m.apply({"params": p}, carry, method=m.step)
  head = m.apply({"params": p}, carry["u"], carry["h0"], carry["h1"], method=m._head)
  np.testing.assert_allclose(pred, x[:, -1] + head, atol=1e-6)             # stale h_{t-1}
  assert not np.allclose(new["h0"], carry["h0"])                            # update consumed u_t
  fed = m.apply({"params": p}, new, pred, method=m.feed)
  np.testing.assert_allclose(fed["u"], pred - x[:, -1], atol=1e-6)          # own prediction fed back
  from stylepred_jax.models import model_spec
  assert model_spec("tprnn").loss == "mse" and model_spec("seq2seq").loss == "mse"


def test_deferred_weight_grads_equal_autodiff(monkeypatch):
  """The recurrent kernels' dW as one product over the seed encoder's scan and the rollout
  together (`models/deferred.py`, from `DEFER_MIN_HIDDEN` on; forced at width 16) == autodiff's
  per-step sum: the loss, every gradient and the tree, teacher forcing on a random mask. The
  jitted train step on it traces once; below the width nothing is deferred."""
  from stylepred_jax import train_step as ts
  from stylepred_jax.configs.base import get_base_config
  from stylepred_jax.models import rnn_baselines
  cfg = get_base_config()
  frames = jax.random.normal(jax.random.PRNGKey(0), (3, 6 + 4, 54))
  mask = jax.random.bernoulli(jax.random.PRNGKey(3), 0.5, (3, 4))
  args = (frames, mask, jax.random.PRNGKey(4), jax.random.PRNGKey(5))
  for model, sites in ((Seq2Seq(H36M_54, num_cond=6, hidden=16), {"gates", "candidate"}),
                       (TPRNN(H36M_54, num_cond=6, hidden=16), {"lstm0", "lstm1"})):
    params = model.init(jax.random.PRNGKey(1), frames[:, :6])["params"]
    assert ts.deferral_probes(model, params, frames[:, :6], 4) is None
    monkeypatch.setattr(rnn_baselines, "DEFER_MIN_HIDDEN", 16)
    probes = ts.deferral_probes(model, params, frames[:, :6], 4)
    assert set(probes) == {"init", "step"} and set(probes["init"]) == set(probes["step"]) == sites
    assert {v.shape[0] for v in probes["init"].values()} == {5}       # the seed scan's 5 steps
    assert {v.shape[0] for v in probes["step"].values()} == {4}       # the unroll's 4
    loss_fn = ts.make_loss_fn(model, cfg.train, "mse")
    # Both sides jitted, as training runs them (eager, each op would compile on its own).
    (v0, _), g0 = jax.jit(jax.value_and_grad(loss_fn, has_aux=True))(params, *args)
    (v1, _), g1 = jax.jit(lambda p, *a: ts.value_and_grad(model, loss_fn, p, *a))(params, *args)
    assert abs(float(v0) - float(v1)) < 1e-6
    assert jax.tree_util.tree_structure(g0) == jax.tree_util.tree_structure(g1)
    for a, b in zip(jax.tree_util.tree_leaves(g0), jax.tree_util.tree_leaves(g1)):
      np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)
    run = ts.RunLength(10, 2)
    state = ts.create_train_state(model, jax.random.PRNGKey(1), frames[:1, :6],
                                  ts.make_optimizer(cfg.train, run))
    step = ts.make_train_step(model, cfg.train, run, loss="mse")
    for _ in range(3):
      state, m = step(state, {"frames": frames}, jax.random.PRNGKey(6))
    assert step._cache_size() == 1 and np.isfinite(float(m["loss"]))
    monkeypatch.setattr(rnn_baselines, "DEFER_MIN_HIDDEN", 512)
