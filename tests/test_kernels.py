"""Every fast path equals its plain formulation (docs/performance.md)."""
import chex
import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from stylepred_jax.configs.base import get_base_config
from stylepred_jax.layout import paper_layout
from stylepred_jax.models import build_model, kernels
from stylepred_jax.models import stylepred as sp
from stylepred_jax.rollout import make_predict_fn, rollout

LAYOUT = paper_layout([f"j{i}" for i in range(25)])


def _max_err(a, b):
  """Largest leafwise max|x - y| / max(1, max|x|): absolute below 1, relative to the leaf's
  scale above (gradients summed over many tokens reach ~1e2, where float32 rounding is ~1e-5).
  In numpy, in float64 (eager jnp would compile each op for each leaf's shape); a NaN
  anywhere gives NaN, which fails every `< tol`."""
  err = lambda x, y: np.max(np.abs(x - y), initial=0.0) / np.fmax(1.0, np.max(np.abs(x), initial=0.0))
  return float(np.max([err(np.asarray(x, np.float64), np.asarray(y, np.float64)) for x, y in
                       zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b))]))


@pytest.mark.parametrize("products", kernels.PRODUCTS)
@pytest.mark.parametrize("n", [2, 3, 5, 6])
def test_interleaved_lstms_equal_flax_rnn(n, products):
  """Zero-state first step, lock-step batched recurrent matmul == two nn.RNN(OptimizedLSTMCell),
  with the recurrent products in each of `kernels.PRODUCTS` (plain, the custom VJPs
  `matmul_t`, `matmul_dx_t`, `matmul_nt`, `matmul_xt`)."""
  hid = 48
  x = jax.random.normal(jax.random.PRNGKey(0), (4, n, 6))

  class Plain(nn.Module):
    @nn.compact
    def __call__(self, x):
      outs = [nn.RNN(nn.OptimizedLSTMCell(hid))(s)[:, -1] for s in (x[:, 0::2], x[:, 1::2])]
      return jnp.concatenate(outs, -1)

  params = Plain().init(jax.random.PRNGKey(1), x)["params"]
  # Random (not zero) biases so every term is exercised.
  params = jax.tree_util.tree_map(lambda p: p + 0.1 * jax.random.normal(jax.random.PRNGKey(2), p.shape),
                                  params)
  plain = lambda p, x: Plain().apply({"params": p}, x)
  fast = lambda p, x: kernels.interleaved_lstms(x, p["OptimizedLSTMCell_0"], p["OptimizedLSTMCell_1"],
                                                products=products)
  assert _max_err(plain(params, x), fast(params, x)) < 1e-5
  loss = lambda f: (lambda p, x: jnp.sum(jnp.sin(f(p, x))))
  gp = jax.grad(loss(plain), argnums=(0, 1))(params, x)
  gf = jax.grad(loss(fast), argnums=(0, 1))(params, x)
  assert _max_err(gp, gf) < 1e-5


def test_recurrent_product_forms_by_width_and_rows():
  """Other forms only from the width on: transposed problems for few rows, NT dots for
  many, (xᵀ)ᵀ W for a product run once on few rows; a bad form is named."""
  assert kernels.product_form(256, 32) == "plain"                  # the :cpu runs keep their bits
  assert kernels.product_form(256, 256) == "plain"
  assert kernels.product_form(1024, 32) == "transposed"
  assert kernels.product_form(1024, 64) == "transposed_dx"
  assert kernels.product_form(1024, 256) == "nt"
  assert kernels.product_form(4000, 32) == "transposed"            # the GMM layer's input
  assert kernels.product_form(1024, 32, once=True) == "xt"         # no weight copy for one product
  assert kernels.product_form(1024, 256, once=True) == "plain"
  assert kernels.product_form(256, 32, once=True) == "plain"
  with pytest.raises(ValueError, match="products='tn'"):
    kernels.interleaved_lstms(jnp.zeros((2, 3, 6)), *[kernels.lstm_param_tree(
        jax.random.PRNGKey(0), 6, 8)] * 2, products="tn")


@pytest.mark.parametrize("rows,once,form", [(3, False, "transposed"), (70, False, "transposed_dx"),
                                            (130, False, "nt"), (5, True, "xt")])
@pytest.mark.parametrize("sampling", ["mean", "component"])
def test_gmm_latent_product_forms_equal_plain(monkeypatch, rows, once, form, sampling):
  """`GMMLatent(fast_products=True)`, its product in `product_form`'s form (the width forced
  to 0 so each row count picks its form; `once`: a rollout's last step) == the plain Dense:
  outputs, KL and gradients."""
  monkeypatch.setattr(kernels, "NT_MIN_HIDDEN", 0)
  assert kernels.product_form(40, rows, once) == form
  h = jax.random.normal(jax.random.PRNGKey(0), (rows, 40))
  mods = [sp.GMMLatent(4, 6, 0.3, sampling, fast_products=f) for f in (False, True)]
  params = mods[0].init({"params": jax.random.PRNGKey(1), "latent": jax.random.PRNGKey(2)}, h, True)

  def loss(mod, p, h):
    z, kl = mod.apply(p, h, True, once, rngs={"latent": jax.random.PRNGKey(3)})
    return jnp.sum(jnp.sin(z)) + jnp.sum(kl), (z, kl)
  (v0, o0), g0 = jax.value_and_grad(lambda p, h: loss(mods[0], p, h), (0, 1), has_aux=True)(params, h)
  (v1, o1), g1 = jax.value_and_grad(lambda p, h: loss(mods[1], p, h), (0, 1), has_aux=True)(params, h)
  assert _max_err((v0, o0), (v1, o1)) < 1e-5
  assert _max_err(g0, g1) < 1e-5


@pytest.mark.parametrize("dot_vjp,lanes", [(False, 0), (True, 0), (False, 4), (True, 16)])
@pytest.mark.parametrize("scale", ["head", "model"])
def test_joint_attention_equals_flax_attention(scale, dot_vjp, lanes):
  """Folded embedding + QKV and the fast attention == Dense + MultiHeadDotProductAttention,
  values and gradients (to the parameters and the frames): the core as einsums or in lane
  layout (`kernels._lane_attend`, its backward written out; 15 sequences, so 4 and 16 lanes
  both pad the last block), the token projection's gradient by autodiff or as products
  (`kernels._project_dot_vjp`, whose forward is the same bits)."""
  frames = jax.random.normal(jax.random.PRNGKey(0), (3, 5, LAYOUT.dim))
  plain = sp.StyleEncoder(LAYOUT, scale=scale, kernels="plain")
  fast = sp.StyleEncoder(LAYOUT, scale=scale, kernels="fast", dot_vjp=dot_vjp, lanes=lanes)
  params = plain.init(jax.random.PRNGKey(1), frames)["params"]
  params = jax.tree_util.tree_map(lambda p: p + 0.1 * jax.random.normal(jax.random.PRNGKey(2), p.shape),
                                  params)
  f = lambda m: (lambda p, x: m.apply({"params": p}, x))
  assert jax.tree_util.tree_structure(params) == jax.tree_util.tree_structure(
      fast.init(jax.random.PRNGKey(1), frames)["params"])
  assert _max_err(f(plain)(params, frames), f(fast)(params, frames)) < 1e-5
  g = lambda m: jax.grad(lambda p, x: jnp.sum(jnp.sin(f(m)(p, x))), argnums=(0, 1))(params, frames)
  assert _max_err(g(plain), g(fast)) < 1e-5
  other = fast.clone(dot_vjp=not dot_vjp)
  np.testing.assert_array_equal(f(fast)(params, frames), f(other)(params, frames))


def _models(**over):
  cfg = get_base_config()
  cfg.model.lstm_hidden = 32
  for k, v in over.items():
    cfg.model[k] = v
  fast = build_model(cfg.model, LAYOUT)
  cfg.model.kernels = "plain"
  return fast, build_model(cfg.model, LAYOUT)


@pytest.mark.parametrize("over", [{}, {"encoder": "fc", "latent": "gaussian"}, {"style_encoder": False}])
def test_model_fast_equals_plain_and_loads_plain_params(over):
  fast, plain = _models(**over)
  x = jax.random.normal(jax.random.PRNGKey(0), (4, 5, LAYOUT.dim))
  params = plain.init(jax.random.PRNGKey(1), x)["params"]        # a checkpoint of the plain model
  a, b = plain.apply({"params": params}, x), fast.apply({"params": params}, x)
  assert _max_err(a, b) < 1e-5


def _carry_shapes(model, num_cond: int):
  """The rollout carry's tree of shapes, traced without compiling (eager, the model's
  initialisation compiles each of its ops on its own: seconds of the suite)."""
  return jax.eval_shape(lambda: model.apply(model.init(jax.random.PRNGKey(3), jnp.zeros((1, num_cond, LAYOUT.dim))),
                                            jnp.zeros((2, num_cond, LAYOUT.dim)), method="init_carry"))


def _assert_rollout_equals_window_rollout(fast, num_cond: int):
  """`fast`'s stateful rollout == the plain window-model rollout of the same module (each
  window re-encoded): predictions, recon and kl (deterministic and sampled), and gradients,
  with teacher forcing on a random mask."""
  window = fast.clone(stateful=False)
  seed = jax.random.normal(jax.random.PRNGKey(0), (3, num_cond + 2, LAYOUT.dim))
  teacher = jax.random.normal(jax.random.PRNGKey(1), (3, 6, LAYOUT.dim))
  mask = jax.random.bernoulli(jax.random.PRNGKey(2), 0.5, (3, 6))
  params = jax.jit(fast.init)(jax.random.PRNGKey(3), seed[:, :num_cond])["params"]

  def run(m, p, train):
    preds, aux = rollout(m, p, seed, 6, train=train, rng=jax.random.PRNGKey(4),
                         teacher=teacher, teacher_mask=mask)
    return preds, aux["recon"], aux["kl"], aux["last"]
  # Jitted, as evaluation and training run it (eager, each op would compile on its own).
  jitted = lambda f: jax.jit(f)(params)
  for train in (False, True):
    assert _max_err(*[jitted(lambda p, m=m: run(m, p, train)) for m in (fast, window)]) < 1e-5
  one = [jitted(lambda p, m=m: rollout(m, p, seed, 1)[0]) for m in (fast, window)]   # the last step only
  assert one[0].shape == (3, 1, LAYOUT.dim) and _max_err(*one) < 1e-5
  assert rollout(fast, params, seed, 0)[0].shape == (3, 0, LAYOUT.dim)     # no step: no peel
  # recon too: with the pipeline, `finish` decodes every step's f_s at once after the scan
  g = lambda m: jitted(jax.grad(lambda p: sum(jnp.sum(jnp.sin(a)) for a in run(m, p, True)[:2])))
  assert _max_err(g(fast), g(window)) < 1e-5


def test_cached_rollout_equals_window_rollout_and_gradients():
  """The frame cache in the carry (one new frame encoded per step) == re-encoding each window."""
  fast, _ = _models()
  assert "lstm" not in _carry_shapes(fast, 5)
  _assert_rollout_equals_window_rollout(fast, 5)


def test_predict_fn_traces_once():
  fast, _ = _models()
  params = fast.init(jax.random.PRNGKey(0), jnp.zeros((1, 5, LAYOUT.dim)))["params"]
  predict = make_predict_fn(fast)
  traced = chex.assert_max_traces(n=1)(lambda p, s: rollout(fast, p, s, 4)[0])
  jitted = jax.jit(traced)
  for i in range(3):
    s = jax.random.normal(jax.random.PRNGKey(i), (2, 5, LAYOUT.dim))
    np.testing.assert_allclose(jitted(params, s), predict(params, s, 4), atol=1e-6)


@pytest.mark.parametrize("n", [2, 3, 4, 5, 6, 7])
def test_pipelined_lstms_equal_window_lstms(n):
  """`pipeline_step` over a rollout's sliding windows == `interleaved_lstms` on each window,
  from the state `pipeline_init` makes, the last window with `last=True` (only its own
  steps); values and gradients (each of `kernels.PRODUCTS`)."""
  hid = 24
  x = jax.random.normal(jax.random.PRNGKey(0), (3, n + 5, 6))
  trees = [jax.tree_util.tree_map(lambda p: p + 0.1, kernels.lstm_param_tree(jax.random.PRNGKey(k), 6, hid))
           for k in (1, 2)]

  def piped(trees, x, products):
    st, outs = kernels.pipeline_init(x[:, :n], *trees, products=products), []
    for s in range(6):                                   # the last window as a rollout ends it
      h, st = kernels.pipeline_step(x[:, s:s + n], st, *trees, products=products, last=s == 5)
      outs.append(h)
    assert st is None
    return jnp.stack(outs)

  window = lambda trees, x: jnp.stack([kernels.interleaved_lstms(x[:, s:s + n], *trees, products="plain")
                                       for s in range(6)])
  for products in kernels.PRODUCTS:
    assert _max_err(window(trees, x), piped(trees, x, products)) < 1e-5
    loss = lambda f: (lambda t, x: jnp.sum(jnp.sin(f(t, x))))
    gw = jax.grad(loss(window), argnums=(0, 1))(trees, x)
    gp = jax.grad(loss(lambda t, x: piped(t, x, products)), argnums=(0, 1))(trees, x)
    assert _max_err(gw, gp) < 1e-5


@pytest.mark.parametrize("num_cond", [5, 6])   # LSTM_1 carries a state; both do (kernel test: N 2-7)
def test_pipelined_rollout_equals_window_rollout(monkeypatch, num_cond):
  """The model's rollout with the LSTM pipeline in its carry == the window-model rollout,
  predictions and gradients, teacher forcing included; width 32 forced onto the pipeline."""
  monkeypatch.setattr(kernels, "PIPELINE_MIN_HIDDEN", 0)
  fast, _ = _models(num_cond=num_cond)
  assert fast.finishes_steps and not fast.clone(stateful=False).finishes_steps
  assert fast.peels_last_step                          # the rollouts below end with step(last=True)
  assert "lstm" in _carry_shapes(fast, num_cond)
  _assert_rollout_equals_window_rollout(fast, num_cond)


@pytest.mark.parametrize("over", [{}, {"num_cond": 6}, {"encoder": "fc", "latent": "gaussian"},
                                  {"forms": True}])
def test_deferred_weight_grads_equal_autodiff(monkeypatch, over):
  """The GMM layer's dW and the LSTMs' gate dW, dW_in, db as one product over the unroll
  (`models/deferred.py`) == autodiff's per-step sum: the paper loss's value, its terms and
  every gradient, teacher forcing on a random mask; width 32 forced onto the pipeline (and
  with `forms`, every product into its `product_form`). The jitted train step on it traces
  once (checked on the default model). Both sides run jitted, as training runs them (eager,
  each of the model's ops compiles on its own: minutes of the suite)."""
  from stylepred_jax import train_step as ts
  monkeypatch.setattr(kernels, "PIPELINE_MIN_HIDDEN", 0)
  default, over = not over, dict(over)
  if over.pop("forms", False):
    monkeypatch.setattr(kernels, "NT_MIN_HIDDEN", 0)
  fast, _ = _models(**over)
  n = fast.num_cond
  cfg = get_base_config()
  frames = jax.random.normal(jax.random.PRNGKey(0), (3, n + 6, LAYOUT.dim))
  params = jax.jit(fast.init)(jax.random.PRNGKey(1), frames[:, :n])["params"]
  params = jax.tree_util.tree_map(lambda p: p + 0.05 * jax.random.normal(jax.random.PRNGKey(2), p.shape),
                                  params)
  mask = jax.random.bernoulli(jax.random.PRNGKey(3), 0.5, (3, 6))
  args = (frames, mask, jax.random.PRNGKey(4), jax.random.PRNGKey(5))
  probes = ts.deferral_probes(fast, params, frames[:, :n], 6)
  sites = {"lstm1_gates", "lstm2_gates"} | ({"gmm_product"} if not over.get("latent") else set())
  assert set(probes) == {"step"} and {k for tree in probes["step"].values() for k in tree} == sites
  assert ts.deferral_probes(fast.clone(stateful=False), params, frames[:, :n], 6) is None
  loss_fn = ts.make_loss_fn(fast, cfg.train)
  with monkeypatch.context() as m:        # the reference runs every step in the scan, as the
    m.setattr(sp.StylePred, "peels_last_step", False)     # deferred rollout does (`rollout`)
    (v0, t0), g0 = jax.jit(jax.value_and_grad(loss_fn, has_aux=True))(params, *args)
  (v1, t1), g1 = jax.jit(lambda p, *a: ts.value_and_grad(fast, loss_fn, p, *a))(params, *args)
  assert _max_err((v0, t0), (v1, t1)) < 1e-6
  assert jax.tree_util.tree_structure(g0) == jax.tree_util.tree_structure(g1)
  assert _max_err(g0, g1) < 1e-5
  if not default:
    return
  run = ts.RunLength(10, 2)
  state = ts.create_train_state(fast, jax.random.PRNGKey(1), frames[:1, :n], ts.make_optimizer(cfg.train, run))
  step = ts.make_train_step(fast, cfg.train, run)
  for _ in range(3):
    state, m = step(state, {"frames": frames}, jax.random.PRNGKey(6))
  assert step._cache_size() == 1 and np.isfinite(float(m["loss"]))


def test_deferred_gradient_to_an_unknown_parameter_is_an_error():
  from stylepred_jax.models import deferred
  grads = {"a": {"kernel": jnp.ones((2, 2))}}
  np.testing.assert_array_equal(deferred.add_into(grads, {"a": {"kernel": jnp.ones((2, 2))}})["a"]["kernel"], 2.0)
  with pytest.raises(KeyError, match="b/kernel"):
    deferred.add_into(grads, {"b": {"kernel": jnp.ones((2, 2))}})


def test_unrolled_training_scan_equals_the_scan_loop(monkeypatch):
  """The training unroll as straight-line code (`rollout(unroll=True)`, on with the pipeline:
  `StylePred.unrolls_training_scan`) == the `lax.scan` loop: the paper loss's value, its terms
  and every gradient, teacher forcing on a random mask; width 32 forced onto the pipeline."""
  from stylepred_jax import train_step as ts
  monkeypatch.setattr(kernels, "PIPELINE_MIN_HIDDEN", 0)
  fast, _ = _models()
  assert fast.unrolls_training_scan
  n = fast.num_cond
  frames = jax.random.normal(jax.random.PRNGKey(0), (3, n + 6, LAYOUT.dim))
  params = jax.jit(fast.init)(jax.random.PRNGKey(1), frames[:, :n])["params"]
  mask = jax.random.bernoulli(jax.random.PRNGKey(3), 0.5, (3, 6))
  args = (frames, mask, jax.random.PRNGKey(4), jax.random.PRNGKey(5))

  def run():                                  # a new loss_fn: jax caches traces per function
    loss_fn = ts.make_loss_fn(fast, get_base_config().train)
    probes = ts.deferral_probes(fast, params, frames[:, :n], 6)     # as `ts.value_and_grad` runs it
    jaxpr = jax.make_jaxpr(lambda p, q: loss_fn(p, *args, probes=q))(params, probes).jaxpr
    loops = [e.params["unroll"] for e in jaxpr.eqns if e.primitive.name == "scan"]
    return loops, jax.jit(lambda p: ts.value_and_grad(fast, loss_fn, p, *args))(params)   # as training runs it
  loops_unrolled, (v1, g1) = run()
  monkeypatch.setattr(type(fast), "unrolls_training_scan", property(lambda self: False))
  loops_scan, (v0, g0) = run()
  assert loops_unrolled in ([6], [True]) and loops_scan == [1]     # the unroll's one scan
  assert _max_err(v0, v1) < 1e-6
  assert _max_err(g0, g1) < 1e-6


def test_deferred_product_of_parts_needs_2d_parts_of_equal_rows():
  """A product of parts (`deferred.product` with tuples) records each part for its dW;
  parts of different row counts are an error that names the product."""
  import flax.linen as nn
  from stylepred_jax.models import deferred

  class Affine(nn.Module):
    rows_b: int

    @nn.compact
    def __call__(self, a):
      b = jnp.ones((self.rows_b, 2))
      w = (jnp.ones((3, 4)), jnp.ones((2, 4)))
      return deferred.product(self, "affine", (a, b), w, lambda xs, ws: xs[0] @ ws[0] + xs[1] @ ws[1])

  a = jnp.ones((5, 3))
  out, st = Affine(5).apply({}, a, mutable=[deferred.INPUTS])
  np.testing.assert_array_equal(out, 5.0)
  assert [x.shape for x in st[deferred.INPUTS]["affine"]] == [(5, 3), (5, 2)]
  with pytest.raises(ValueError, match="'affine'.*equal rows"):
    Affine(4).apply({}, a, mutable=[deferred.INPUTS])
  dw = deferred.weight_grads({"p": (jnp.ones((2, 5, 3)), jnp.ones((2, 5, 1)))}, {"p": jnp.ones((2, 5, 4))})
  assert [x.shape for x in dw["p"]] == [(3, 4), (1, 4)] and float(dw["p"][1][0, 0]) == 10.0
  # two phases of one product: one stack of rows (`deferred.joined`), parts each
  both = deferred.joined({"init": {"m": {"p": (jnp.ones((3, 5, 3)), jnp.ones((3, 5, 1)))}},
                          "step": {"m": {"p": (jnp.ones((2, 5, 3)), jnp.ones((2, 5, 1)))},
                                   "q": jnp.ones((2, 1))}})
  assert [x.shape for x in both["m"]["p"]] == [(5, 5, 3), (5, 5, 1)] and both["q"].shape == (2, 1)
  with pytest.raises(ValueError, match="expected 'init' and/or 'step'"):
    deferred.joined({"steps": {}})


def test_deferred_weight_grads_in_column_blocks_equal_one_product():
  """`weight_grads(column_blocks=...)`: a product's parts at least w inputs wide are formed
  w output columns at a time (one LSTM gate each), bit-identical to the one product; the
  narrower parts, and products not named, are formed whole."""
  from stylepred_jax.models import deferred
  keys = jax.random.split(jax.random.PRNGKey(0), 4)
  x = {"m": {"p": (jax.random.normal(keys[0], (3, 5, 8)), jax.random.normal(keys[1], (3, 5, 2)))},
       "q": jax.random.normal(keys[2], (3, 5, 8))}
  g = {"m": {"p": jax.random.normal(keys[3], (3, 5, 32))}, "q": jax.random.normal(keys[3], (3, 5, 32))}
  whole = jax.jit(deferred.weight_grads)(x, g)
  blocked_fn = jax.jit(lambda a, b: deferred.weight_grads(a, b, {("m", "p"): 8}))
  blocked = blocked_fn(x, g)
  for a, b in zip(jax.tree_util.tree_leaves(whole), jax.tree_util.tree_leaves(blocked)):
    np.testing.assert_array_equal(a, b)
  hlo = blocked_fn.lower(x, g).as_text()
  assert hlo.count("dot_general") == 4 + 1 + 1        # p's 8-wide part in 4 blocks; its 2-wide part and q whole
