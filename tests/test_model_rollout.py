import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from stylepred_jax.data import synthetic
from stylepred_jax.models import build_model
from stylepred_jax.models.stylepred import joint_tokens
from stylepred_jax.rollout import make_predict_fn, rollout

LAYOUT = synthetic.layout()


def _model(smoke, **over):
  cfg = smoke.model
  for k, v in over.items():
    cfg[k] = v
  return build_model(cfg, LAYOUT)


def _init(model, b=3):
  x = jax.random.normal(jax.random.PRNGKey(1), (b, model.num_cond, LAYOUT.dim))
  params = model.init({"params": jax.random.PRNGKey(0), "latent": jax.random.PRNGKey(2)}, x)["params"]
  return params, x


@pytest.mark.parametrize("over", [{}, {"style_encoder": False}, {"encoder": "fc", "latent": "gaussian"},
                                  {"sampling": "component"}, {"num_cond": 2}, {"num_cond": 6}])
def test_output_shapes_and_residual(smoke, over):
  model = _model(smoke, **over)
  params, x = _init(model)
  out = model.apply({"params": params}, x, train=True, rngs={"latent": jax.random.PRNGKey(3)})
  chex.assert_shape(out["pred"], (3, LAYOUT.dim))
  chex.assert_shape(out["kl"], (3,))
  if over.get("style_encoder", True):
    chex.assert_shape(out["recon"], (3, LAYOUT.dim))
    assert "style" in params and "latent" in params
  else:
    assert "recon" not in out and "style" not in params
  # Residual with a small last layer: the untrained model is close to zero-velocity.
  delta = np.abs(np.asarray(out["pred"] - x[:, -1])).mean()
  assert delta < 0.2 * np.abs(np.asarray(x)).mean()


def test_eval_is_deterministic_train_samples(smoke):
  model = _model(smoke)
  params, x = _init(model)
  a = model.apply({"params": params}, x)["pred"]
  b = model.apply({"params": params}, x)["pred"]
  np.testing.assert_array_equal(a, b)
  t1 = model.apply({"params": params}, x, train=True, rngs={"latent": jax.random.PRNGKey(5)})["pred"]
  t2 = model.apply({"params": params}, x, train=True, rngs={"latent": jax.random.PRNGKey(6)})["pred"]
  assert not np.allclose(t1, t2)


def test_gmm_latent_kl_is_squared_norm_of_mixture_mean():
  from stylepred_jax.models.stylepred import GMMLatent
  lat = GMMLatent(num_components=3, latent_dim=4)
  h = jax.random.normal(jax.random.PRNGKey(0), (5, 7))
  p = lat.init({"params": jax.random.PRNGKey(1)}, h, False)
  z, kl = lat.apply(p, h, False)
  np.testing.assert_allclose(kl, jnp.sum(z**2, -1), rtol=1e-6)
  keys = jax.random.split(jax.random.PRNGKey(9), 4000)
  zs = jax.vmap(lambda k: lat.apply(p, h, True, rngs={"latent": k})[0])(keys)
  np.testing.assert_allclose(zs.std(0).mean(), 0.5, atol=0.01)  # constant sigma
  np.testing.assert_allclose(zs.mean(0), z, atol=0.05)           # 6 standard errors


def test_style_tokens_follow_the_layout():
  x = jnp.arange(LAYOUT.dim, dtype=jnp.float32)[None, None]
  tok = joint_tokens(x, LAYOUT)
  assert tok.shape == (1, 1, LAYOUT.num_joints, 3)
  np.testing.assert_array_equal(tok[0, 0, 1], [9, 10, 11])
  reduced = LAYOUT.select([i for i in range(LAYOUT.dim) if i != 10])
  tok2 = joint_tokens(jnp.arange(reduced.dim, dtype=jnp.float32)[None, None], reduced)
  np.testing.assert_array_equal(tok2[0, 0, 1], [9, 0, 10])  # dropped component reads as 0


def test_rollout_equals_python_loop_of_single_steps(smoke):
  model = _model(smoke)
  params, _ = _init(model)
  seed = jax.random.normal(jax.random.PRNGKey(7), (4, 10, LAYOUT.dim))
  preds = make_predict_fn(model)(params, seed, horizon=6)
  window = seed[:, -model.num_cond:]
  loop = []
  for _ in range(6):
    nxt = model.apply({"params": params}, window)["pred"]
    loop.append(nxt)
    window = jnp.concatenate([window[:, 1:], nxt[:, None]], 1)
  np.testing.assert_allclose(preds, jnp.stack(loop, 1), rtol=1e-5, atol=1e-5)


def test_rollout_teacher_forcing_feeds_ground_truth(smoke):
  model = _model(smoke)
  params, _ = _init(model)
  frames = jax.random.normal(jax.random.PRNGKey(8), (2, model.num_cond + 4, LAYOUT.dim))
  n = model.num_cond
  preds, _ = rollout(model, params, frames[:, :n], 4, teacher=frames[:, n:],
                     teacher_mask=jnp.ones((2, 4), bool))
  one_step = jnp.stack([model.apply({"params": params}, frames[:, k:k + n])["pred"]
                        for k in range(4)], 1)
  np.testing.assert_allclose(preds, one_step, rtol=1e-5, atol=1e-5)
  free, _ = rollout(model, params, frames[:, :n], 4, teacher=frames[:, n:],
                    teacher_mask=jnp.zeros((2, 4), bool))
  np.testing.assert_allclose(free, make_predict_fn(model)(params, frames[:, :n], horizon=4),
                             rtol=1e-5, atol=1e-5)


def test_predict_compiles_once_per_shape(smoke):
  model = _model(smoke)
  params, _ = _init(model)

  @chex.assert_max_traces(n=1)
  def body(params, seed):
    preds, _ = rollout(model, params, seed, 5)
    return preds
  f = jax.jit(body)
  for i in range(3):
    seed = jax.random.normal(jax.random.PRNGKey(i), (4, 8, LAYOUT.dim))
    f(params, seed).block_until_ready()


def test_baselines_rollout(smoke):
  for name in ("zero_velocity", "constant_velocity"):
    model = _model(smoke, name=name)
    seed = jnp.cumsum(jnp.ones((2, 5, LAYOUT.dim)), axis=1)  # frames 1, 2, 3, 4, 5
    preds = make_predict_fn(model)({}, seed, horizon=3)
    want = 5.0 if name == "zero_velocity" else jnp.array([6.0, 7.0, 8.0])[None, :, None]
    np.testing.assert_allclose(preds, jnp.broadcast_to(want, preds.shape))
