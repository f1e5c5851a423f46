"""Fast, exact kernels for the paper model's shapes (docs/performance.md).

Two pieces of the model dominate its cost on CPU, and both are written here
as plain `jax.numpy` arranged for XLA:CPU, on parameter trees that are
*identical* to the generic Flax formulation (so checkpoints are shared):

* `interleaved_lstms`: the multi-scale temporal encoder (paper sec. 4.2.2).
  Each prediction re-encodes its window from a zero state, so the first cell
  step of each LSTM has no recurrent matmul and no forget gate, and the two
  LSTMs advance in lock-step: at step t both read one frame, so their
  recurrent matmuls are one batched `dot_general` over a stacked weight.
  From width `NT_MIN_HIDDEN` on, those products of few rows and their
  backward's dh run as transposed problems (`_t_dot`), those of many rows as
  NT dots on a transposed weight copy (`product_form`, `product_fn`).
  Equal to `flax.linen.RNN(OptimizedLSTMCell)` run on frames 1, 3, 5, ... and
  2, 4, ... (tests/test_kernels.py).
* `pipeline_init` / `pipeline_step`: the same encoder inside a rollout, where
  each window is the last one slid by a frame. The LSTM steps of the next
  windows that do not need the newest frame are computed one rollout step
  early and carried, so each step makes one recurrent product per LSTM
  ((L - 1) B rows) instead of L - 1 dependent ones (`StylePred.step`).
* `joint_attention`: the style encoder's spatial self-attention over joints
  (eq. 4-7). The token embedding and the Q/K/V projections compose into one
  3 -> 3*32 map with a per-joint bias; the scores and the weighted sum over the
  4-wide heads are einsums, or (`lanes`) loops of broadcast multiply-adds with
  the sequences laid out minor (`_lane_attend`). Equal to `Dense` +
  `MultiHeadDotProductAttention`.
"""
from __future__ import annotations

import math
from typing import Mapping

import jax
import jax.numpy as jnp

GATES = ("i", "f", "g", "o")   # OptimizedLSTMCell's gate order


def lstm_param_tree(key: jax.Array, in_dim: int, hidden: int, dtype=jnp.float32) -> dict:
  """Parameters of one LSTM, laid out as `nn.OptimizedLSTMCell(hidden)` lays them out.

  `{"ii": {"kernel"}, ..., "hi": {"kernel", "bias"}, ...}` with the
  cell's default initialisers: LeCun-normal input kernels, orthogonal
  recurrent kernels, zero biases.
  """
  keys = jax.random.split(key, 8)
  lecun = jax.nn.initializers.lecun_normal()
  orth = jax.nn.initializers.orthogonal()
  cell = {}
  for k, g in enumerate(GATES):
    cell[f"i{g}"] = {"kernel": lecun(keys[k], (in_dim, hidden), dtype)}
    cell[f"h{g}"] = {"kernel": orth(keys[4 + k], (hidden, hidden), dtype),
                     "bias": jnp.zeros((hidden,), dtype)}
  return cell


def _fused(tree: Mapping) -> tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray]:
  """(W_in (I, 4H), W_rec (H, 4H), b (4H,)) in gate order i, f, g, o."""
  c = tree
  wi = jnp.concatenate([c[f"i{g}"]["kernel"] for g in GATES], -1)
  wh = jnp.concatenate([c[f"h{g}"]["kernel"] for g in GATES], -1)
  b = jnp.concatenate([c[f"h{g}"]["bias"] for g in GATES], -1)
  return wi, wh, b


def gate_param_grads(dw_rec: jnp.ndarray, dw_in: jnp.ndarray, db: jnp.ndarray) -> dict:
  """The gradients of `_fused`'s W_rec (H, 4H), W_in (I, 4H) and b ((1, 4H) or (4H,)) as
  the cell's tree `{"hi": {"kernel", "bias"}, "ii": {"kernel"}, ...}`."""
  split = lambda a: jnp.split(a, 4, axis=-1)
  return {**{f"h{g}": {"kernel": w, "bias": d.reshape(-1)}
             for g, w, d in zip(GATES, split(dw_rec), split(db))},
          **{f"i{g}": {"kernel": w} for g, w in zip(GATES, split(dw_in))}}


def _gates(z: jnp.ndarray):
  i, f, g, o = jnp.split(z, 4, axis=-1)
  return jax.nn.sigmoid(i), jax.nn.sigmoid(f), jnp.tanh(g), jax.nn.sigmoid(o)


def _t_dot(a: jnp.ndarray, b: jnp.ndarray) -> jnp.ndarray:
  """a @ b^T computed as the transposed problem (b @ a^T)^T.

  For a of few rows (B <= 64) against a (1024 x 4096) weight b, XLA:CPU's library
  runs b a^T 1.2-1.8x faster than any operand layout of a b^T: the weight is the
  streamed operand, not the one packed on every call (docs/performance.md, ninth
  round). The barrier keeps XLA from folding the transpose back into the product.
  """
  return jnp.swapaxes(jax.lax.optimization_barrier(jnp.einsum("...nk,...mk->...nm", b, a)), -1, -2)


@jax.custom_vjp
def matmul_t(x: jnp.ndarray, w: jnp.ndarray) -> jnp.ndarray:
  """x @ w for few rows of x: forward x w = x (w^T)^T on a transposed copy of w and the
  backward's dx = g w^T, both as transposed problems (`_t_dot`); dw = x^T g as usual.

  The copy is made where the product is traced; XLA makes it once for products on the
  same weight (the unrolled training steps) and hoists it out of a scan.
  """
  return _t_dot(x, _transposed(w))


def _weight_grad(x: jnp.ndarray, g: jnp.ndarray) -> jnp.ndarray:
  """dw = x^T g of a product x @ w, the same in every form's backward."""
  return jnp.einsum("...bh,...bg->...hg", x, g)


def _t_bwd(res, g):
  """The backward of `matmul_t` and `matmul_dx_t`: dx = g w^T transposed, dw = x^T g."""
  x, w = res
  return _t_dot(g, w), _weight_grad(x, g)


matmul_t.defvjp(lambda x, w: (matmul_t(x, w), (x, w)), _t_bwd)


def _plain(x: jnp.ndarray, w: jnp.ndarray) -> jnp.ndarray:
  """x @ w over the last two axes, as XLA is given it."""
  return jnp.einsum("...bh,...hg->...bg", x, w)


@jax.custom_vjp
def matmul_dx_t(x: jnp.ndarray, w: jnp.ndarray) -> jnp.ndarray:
  """x @ w as the plain product; its backward's dx = g w^T as a transposed problem."""
  return _plain(x, w)


matmul_dx_t.defvjp(lambda x, w: (matmul_dx_t(x, w), (x, w)), _t_bwd)


@jax.custom_vjp
def matmul_xt(x: jnp.ndarray, w: jnp.ndarray) -> jnp.ndarray:
  """x @ w for few rows of x without a weight copy: the dot (xᵀ)ᵀ w on a transposed copy of
  x (small), which XLA:CPU runs 1.1-1.9x faster than x w below 128 rows at the recurrent
  and GMM shapes (docs/performance.md, nineteenth round); backward as `matmul_dx_t`'s."""
  return jnp.einsum("...km,...kn->...mn", jax.lax.optimization_barrier(jnp.swapaxes(x, -1, -2)), w)


matmul_xt.defvjp(lambda x, w: (matmul_xt(x, w), (x, w)), _t_bwd)


@jax.custom_vjp
def matmul_nt(x: jnp.ndarray, w: jnp.ndarray) -> jnp.ndarray:
  """x @ w for many rows of x: an NT dot x (wᵀ)ᵀ on a transposed copy of w, which XLA:CPU
  runs 4-17 % faster than x w from 128 rows (docs/performance.md, tenth round); backward
  dx = g wᵀ, dw = xᵀ g. The copy is made once per weight, as for `matmul_t`."""
  return jnp.einsum("...bk,...gk->...bg", x, _transposed(w))


def _nt_bwd(res, g):
  x, w = res
  return jnp.einsum("...bg,...hg->...bh", g, w), _weight_grad(x, g)


matmul_nt.defvjp(lambda x, w: (matmul_nt(x, w), (x, w)), _nt_bwd)


def _transposed(w: jnp.ndarray) -> jnp.ndarray:
  """w with its last two axes swapped, materialised (the barrier keeps XLA from folding
  the transpose back into the dot)."""
  return jax.lax.optimization_barrier(jnp.swapaxes(jax.lax.stop_gradient(w), -1, -2))


# From this contraction width on (the recurrent products' hidden size, the GMM layer's
# input) products run in the form their row count is fastest in on XLA:CPU: below
# NT_MAX_ROWS rows as transposed problems forward and backward (`matmul_t`, on a transposed
# copy of the weight made once a step), below DX_T_MAX_ROWS with the backward's dx only
# transposed (`matmul_dx_t`: a forward of 64 rows is about as fast plain, without the copy),
# and from DX_T_MAX_ROWS on as NT dots (`matmul_nt`); a product run once (no copy made for
# it) below DX_T_MAX_ROWS rows on a transposed copy of its few-row operand (`matmul_xt`).
# Below the width the products stay plain, so the `:cpu` runs keep their bits
# (docs/performance.md).
NT_MIN_HIDDEN = 512
NT_MAX_ROWS = 64
DX_T_MAX_ROWS = 128
PRODUCTS = ("plain", "transposed", "transposed_dx", "nt", "xt")


def _lstm_plan(n: int) -> tuple[tuple[int, int], tuple[int, int]]:
  """(steps L, first window position) of LSTM_1 (positions 0, 2, ...) and LSTM_2 (1, 3, ...)."""
  return ((n + 1) // 2, 0), (n // 2, 1)


def _first(z: jnp.ndarray, hid: int):
  """The zero-state cell step: c = i * g, no forget gate, no recurrent product."""
  c = jax.nn.sigmoid(z[..., :hid]) * jnp.tanh(z[..., 2 * hid:3 * hid])
  return c, jax.nn.sigmoid(z[..., 3 * hid:]) * jnp.tanh(c)


def _cell(z: jnp.ndarray, c: jnp.ndarray):
  """One LSTM cell step from its gate pre-activations z = x W_in + b + h W_rec.

  The barrier makes XLA:CPU write c' once and read it for h': without it, the h'
  fusion recomputes c' and so three of the gates' transcendentals (same bits
  either way; ~2 % of the paper-size rollout, docs/performance.md).
  """
  i, f, g, o = _gates(z)
  c = jax.lax.optimization_barrier(f * c + i * g)
  return c, o * jnp.tanh(c)


def product_form(width: int, rows: int, once: bool = False) -> str:
  """The `PRODUCTS` entry a product of contraction `width` and `rows` rows uses by default.

  `once`: the product runs once, outside any scan (`pipeline_init`, a rollout's last
  step): no transposed weight copy, which costs more than it saves for one product; below
  DX_T_MAX_ROWS rows `matmul_xt`, else plain.
  """
  if width < NT_MIN_HIDDEN:
    return "plain"
  if once:
    return "xt" if rows < DX_T_MAX_ROWS else "plain"
  if rows >= DX_T_MAX_ROWS:
    return "nt"
  return "transposed" if rows < NT_MAX_ROWS else "transposed_dx"


def product_fn(form: str):
  """The product x @ w (over the last two axes) in the form `form`, one of `PRODUCTS`;
  every form has the same values and gradients up to float rounding."""
  fns = {"plain": _plain, "transposed": matmul_t, "transposed_dx": matmul_dx_t, "nt": matmul_nt,
         "xt": matmul_xt}
  if form not in fns:
    raise ValueError(f"kernels: products={form!r}; expected one of {PRODUCTS} or None")
  return fns[form]


def _rec_fn(hid: int, products: str | None, rows: int, once: bool = False):
  """The recurrent product h @ w for `rows` rows in one of `PRODUCTS`; default: `product_form`."""
  return product_fn(product_form(hid, rows, once) if products is None else products)


def interleaved_lstms(x: jnp.ndarray, lstm1: Mapping, lstm2: Mapping,
                      products: str | None = None) -> jnp.ndarray:
  """Final hidden states of LSTM_1 over x[:, 0::2] and LSTM_2 over x[:, 1::2], from zero state.

  Args:
    x: (B, N, I) window inputs, N >= 2 (static).
    lstm1, lstm2: parameter trees as `lstm_param_tree` makes them.
    products: how the recurrent products run, one of `PRODUCTS` (same values, other
      operand layouts); default: `product_form`'s rule.

  Returns:
    (B, 2H): [h_1, h_2], the last outputs of the two LSTMs concatenated.
  """
  wi1, wh1, b1 = _fused(lstm1)
  wi2, wh2, b2 = _fused(lstm2)
  hid = wh1.shape[0]
  rec = _rec_fn(hid, products, x.shape[0])
  # Input projections of every frame at once (tiny: I = 6), biases folded in.
  z1 = jnp.einsum("bti,ig->btg", x[:, 0::2], wi1) + b1                # (B, L1, 4H)
  z2 = jnp.einsum("bti,ig->btg", x[:, 1::2], wi2) + b2                # (B, L2, 4H)
  l1, l2 = z1.shape[1], z2.shape[1]
  c1, h1 = _first(z1[:, 0], hid)
  c2, h2 = _first(z2[:, 0], hid)
  wh = None
  for t in range(1, l1):
    if t < l2:                            # both LSTMs step: one batched recurrent matmul
      if wh is None:
        wh = jnp.stack([wh1, wh2])
      r = rec(jnp.stack([h1, h2]), wh)
      c1, h1 = _cell(z1[:, t] + r[0], c1)
      c2, h2 = _cell(z2[:, t] + r[1], c2)
    else:
      c1, h1 = _cell(z1[:, t] + rec(h1, wh1), c1)
  return jnp.concatenate([h1, h2], -1)


# From this hidden size on, the paper model's rollouts (evaluation and the training unroll)
# run the LSTMs through `pipeline_step`: 15-20 % off the paper-size train step, about 10 % at
# H = 256, where it is not used so that the `:cpu` runs stay bit-identical to the code that
# made them (the larger products round differently; docs/performance.md).
PIPELINE_MIN_HIDDEN = 512


def _input_proj(x: jnp.ndarray, wi: jnp.ndarray, b: jnp.ndarray) -> jnp.ndarray:
  """x W_in + b for the LSTMs' few (I = 6) inputs, as broadcast multiply-adds that XLA fuses
  into the cell's element-wise work instead of a (rows, 4H) product written and read back;
  the backward as products (`_project_dot_vjp`). 2-3 % off the paper-size rollout and train
  step (docs/performance.md, tenth round)."""
  return _project_dot_vjp(x, wi, b)


def pipeline_init(x: jnp.ndarray, lstm1: Mapping, lstm2: Mapping,
                  products: str | None = None) -> tuple:
  """The in-flight LSTM states `pipeline_step` expects before the first window `x` (B, N, I).

  Entry j of LSTM k (L steps, first position o) is the state after step j + 1 of the
  window L - 3 - j frames ahead of `x`; its frames all lie in `x` (they are
  positions L - 3 - j + o + 2i, at most N - 2). None for an LSTM of L <= 2 steps.
  """
  out = []
  for tree, (steps, o) in zip((lstm1, lstm2), _lstm_plan(x.shape[1])):
    if steps <= 2:
      out.append(None)
      continue
    wi, wh, b = _fused(tree)
    hid = wh.shape[0]
    rec = _rec_fn(hid, products, x.shape[0], once=True)
    hs, cs = [], []
    for j in range(steps - 2):
      v = steps - 3 - j
      c, h = _first(_input_proj(x[:, v + o], wi, b), hid)
      for i in range(1, j + 2):
        c, h = _cell(_input_proj(x[:, v + o + 2 * i], wi, b) + rec(h, wh), c)
      hs.append(h)
      cs.append(c)
    out.append((tuple(hs), tuple(cs)))
  return tuple(out)


def pipeline_step(x: jnp.ndarray, state: tuple, lstm1: Mapping, lstm2: Mapping,
                  products: str | None = None, product=None,
                  last: bool = False) -> tuple[jnp.ndarray, tuple]:
  """`interleaved_lstms(x)` for a rollout's window, one recurrent product per LSTM.

  In a rollout window s + 1 is window s slid by one frame, and each window's
  LSTMs restart from zero, so the states of later windows that do not need the
  newest frame can be computed early. At window s, LSTM k (L steps, positions
  o, o + 2, ...) advances step t = 1 .. L - 1 of window s + L - 1 - t: its
  frame is position L - 1 + t + o of window s (at most N - 1), and all L - 1
  rows go through one (L - 1) B-row product with W_rec instead of L - 1
  B-row products in sequence. Step L - 1 finishes window s; the others are
  carried (`state`, as `pipeline_init` makes it for the first window).

  `product(k, x, w, fn)`, if given, computes LSTM k's gate pre-activations fn(x, w)
  (k = 0, 1) of the carried steps, the affine map [h, x_t, 1] [W_rec; W_in; b] given
  as the parts x = (h, x_t, ones), w = (W_rec, W_in, b), e.g. through `deferred.product`.

  `last`: window `x` is the rollout's last, so only step L - 1 runs (B rows per LSTM
  instead of (L - 1) B; the later windows' steps would be thrown away), its products in
  `product_form`'s form for a product run `once` (after the scan), and the state
  returned is None.

  Returns:
    (B, 2H) [h_1, h_2] of window `x`, equal to `interleaved_lstms(x)` up to
    float rounding, and the state for the next window.
  """
  product = product or (lambda k, h, w, fn: fn(h, w))
  outs, new = [], []
  for k, (tree, (steps, o), st) in enumerate(zip((lstm1, lstm2), _lstm_plan(x.shape[1]), state)):
    wi, wh, b = _fused(tree)
    hid = wh.shape[0]
    if steps == 1:
      outs.append(_first(_input_proj(x[:, o], wi, b), hid)[1])
      new.append(None)
      continue
    bsz = x.shape[0]
    if st and last:                                                            # window s's step L - 1 only
      hp, cp, first = st[0][-1:], st[1][-1:], 2 * steps - 2 + o
    else:
      c0, h0 = _first(_input_proj(x[:, steps - 2 + o], wi, b), hid)             # step 0, window s+L-2
      hp, cp = (h0, *st[0]) if st else (h0,), (c0, *st[1]) if st else (c0,)
      first = steps + o
    rows = len(hp) * bsz
    h = jnp.concatenate(hp) if len(hp) > 1 else hp[0]                          # row t B + b: step t + 1
    xin = jnp.swapaxes(x[:, first:2 * steps - 1 + o], 0, 1).reshape(rows, -1)  # its frames
    rec = _rec_fn(hid, products, rows, once=last)
    z = product(k, (h, xin, jnp.ones((rows, 1), h.dtype)), (wh, wi, b[None]),   # (rows, 4H)
                lambda xs, ws: _input_proj(xs[1], ws[1], ws[2]) + rec(xs[0], ws[0]))
    cs, hs = zip(*[_cell(z[t * bsz:(t + 1) * bsz], cp[t]) for t in range(len(hp))])
    outs.append(hs[-1])
    new.append((hs[:-1], cs[:-1]) if steps > 2 else None)
  return jnp.concatenate(outs, -1), (None if last else tuple(new))


def attention_param_tree(key: jax.Array, num_heads: int, qkv_dim: int, out_dim: int,
                         in_dim: int, dtype=jnp.float32) -> dict:
  """`MultiHeadDotProductAttention` parameters: query/key/value/out DenseGeneral trees."""
  hd = qkv_dim // num_heads
  ks = jax.random.split(key, 4)
  lecun = jax.nn.initializers.lecun_normal()
  tree = {}
  for k, name in zip(ks[:3], ("query", "key", "value")):
    w = lecun(k, (in_dim, qkv_dim), dtype).reshape(in_dim, num_heads, hd)
    tree[name] = {"kernel": w, "bias": jnp.zeros((num_heads, hd), dtype)}
  w = lecun(ks[3], (qkv_dim, out_dim), dtype).reshape(num_heads, hd, out_dim)
  tree["out"] = {"kernel": w, "bias": jnp.zeros((out_dim,), dtype)}
  return tree


def _project(tok: jnp.ndarray, w_tok: jnp.ndarray, b_tok: jnp.ndarray) -> jnp.ndarray:
  """b_tok + tok @ w_tok for a C = 3 contraction, as a sum of broadcast products (one loop)."""
  return b_tok + sum(tok[..., c:c + 1] * w_tok[c] for c in range(tok.shape[-1]))


@jax.custom_vjp
def _project_dot_vjp(tok, w_tok, b_tok):
  """`_project` whose backward is two products over all rows instead of reductions.

  Autodiff of the broadcast form reduces the 96-wide cotangent once per input
  channel (three slow row reductions for d tok); here d tok = g w_tokᵀ and
  d w_tok = tokᵀ g. Same values up to float rounding.
  """
  return _project(tok, w_tok, b_tok)


def _project_fwd(tok, w_tok, b_tok):
  return _project(tok, w_tok, b_tok), (tok, w_tok, b_tok.shape)


def _project_bwd(res, g):
  tok, w_tok, b_shape = res
  rows = g.reshape(-1, g.shape[-1])
  d_tok = (rows @ w_tok.T).reshape(tok.shape)
  d_w = tok.reshape(-1, tok.shape[-1]).T @ rows
  return d_tok, d_w, g.reshape((-1,) + b_shape).sum(0)


_project_dot_vjp.defvjp(_project_fwd, _project_bwd)


# The attention core for one sequence is 25 x 25 scores per head from 4-wide
# heads: thousands of tiny products. In lane layout the sequences (all leading
# axes, flattened) are cut into blocks of ATTENTION_LANES and laid out minor,
# (blocks, H, J, D, lanes), so every contraction is a short loop of broadcast
# multiply-adds that vectorises across sequences; the backward is written out
# (`_lane_attend_bwd`) so that autodiff adds no reductions of its own. At the
# paper's shapes the encoder's value and gradient took 1.6x / 1.7x less time than
# with the einsums at batch 32 / 160; the rollout's forward is unchanged
# (docs/performance.md, seventh round).
ATTENTION_LANES = 16


def _lane_sum(terms: list) -> jnp.ndarray:
  out = terms[0]
  for t in terms[1:]:
    out = out + t
  return out


def _lane_scores(a: jnp.ndarray, b: jnp.ndarray) -> jnp.ndarray:
  """(c, H, I, D, l), (c, H, J, D, l) -> (c, H, I, J, l): Σ_d a_id b_jd."""
  return _lane_sum([a[:, :, :, None, d] * b[:, :, None, :, d] for d in range(a.shape[3])])


def _lane_mix(p: jnp.ndarray, x: jnp.ndarray) -> jnp.ndarray:
  """(c, H, I, J, l), (c, H, J, D, l) -> (c, H, I, D, l): Σ_j p_ij x_jd."""
  return _lane_sum([p[:, :, :, j, None] * x[:, :, None, j] for j in range(p.shape[3])])


def _lane_mix_t(p: jnp.ndarray, x: jnp.ndarray) -> jnp.ndarray:
  """(c, H, I, J, l), (c, H, I, D, l) -> (c, H, J, D, l): Σ_i p_ij x_id."""
  return _lane_sum([p[:, :, i, :, None] * x[:, :, None, i] for i in range(p.shape[2])])


def _lane_softmax(s: jnp.ndarray) -> jnp.ndarray:
  e = jnp.exp(s - jnp.max(s, axis=3, keepdims=True))
  return e / jnp.sum(e, axis=3, keepdims=True)


@jax.custom_vjp
def _lane_attend(q: jnp.ndarray, k: jnp.ndarray, v: jnp.ndarray) -> jnp.ndarray:
  """softmax_j(q kᵀ) v per head in lane layout: (c, H, J, D, l) each -> (c, H, J, D, l)."""
  return _lane_mix(_lane_softmax(_lane_scores(q, k)), v)


def _lane_attend_fwd(q, k, v):
  p = _lane_softmax(_lane_scores(q, k))
  return _lane_mix(p, v), (q, k, v, p)


def _lane_attend_bwd(res, do):
  q, k, v, p = res
  dp = _lane_scores(do, v)                                  # d o / d p
  ds = p * (dp - jnp.sum(dp * p, axis=3, keepdims=True))    # through the softmax
  return _lane_mix(ds, k), _lane_mix_t(ds, q), _lane_mix_t(p, do)


_lane_attend.defvjp(_lane_attend_fwd, _lane_attend_bwd)


def _attend(q: jnp.ndarray, k: jnp.ndarray, v: jnp.ndarray, lanes: int) -> jnp.ndarray:
  """softmax(q kᵀ) v per head, (..., J, H, D) each: einsums, or `_lane_attend` in blocks of
  `lanes` sequences (the last block zero-padded)."""
  if not lanes:
    p = jax.nn.softmax(jnp.einsum("...ihd,...jhd->...hij", q, k), axis=-1)
    return jnp.einsum("...hij,...jhd->...ihd", p, v)
  lead, shape = q.shape[:-3], q.shape[-3:]
  n = math.prod(lead)
  pad = -n % lanes

  def to_lanes(x):
    x = x.reshape((n,) + shape)
    x = jnp.pad(x, ((0, pad), (0, 0), (0, 0), (0, 0))) if pad else x
    return jnp.transpose(x.reshape((-1, lanes) + shape), (0, 3, 2, 4, 1))

  o = _lane_attend(to_lanes(q), to_lanes(k), to_lanes(v))
  o = jnp.transpose(o, (0, 4, 2, 1, 3)).reshape((-1,) + shape)
  return o[:n].reshape(lead + shape)


def joint_attention(tok: jnp.ndarray, embed_kernel: jnp.ndarray, embed_bias: jnp.ndarray,
                    joint_embed: jnp.ndarray, attn: Mapping, scale: float,
                    dot_vjp: bool = False, lanes: int = 0) -> jnp.ndarray:
  """Self-attention over joint tokens, with the token embedding folded into Q/K/V.

  Args:
    tok: (..., J, C) per-joint inputs (C = 3 exp-map values).
    embed_kernel, embed_bias: the token Dense (C, D), (D,).
    joint_embed: (J, D) learned joint embedding added to each token.
    attn: `attention_param_tree` layout.
    scale: multiplies the scores (1/sqrt(head width) or 1/sqrt(D)).
    dot_vjp: the token projection's gradient as products (`_project_dot_vjp`; the same
      forward, gradients equal up to rounding).
    lanes: the attention core in lane layout, blocks of this many sequences
      (`_lane_attend`, `ATTENTION_LANES`; equal up to rounding); 0: einsums.

  Returns:
    (..., J, D_out) attention outputs.
  """
  h, hd = attn["query"]["bias"].shape
  w = jnp.concatenate([attn[n]["kernel"].reshape(-1, h * hd) for n in ("query", "key", "value")], -1)
  b = jnp.concatenate([attn[n]["bias"].reshape(h * hd) for n in ("query", "key", "value")], -1)
  w_tok = embed_kernel @ w                                        # (C, 3QKV)
  b_tok = (embed_bias + joint_embed) @ w + b                      # (J, 3QKV)
  qkv = (_project_dot_vjp if dot_vjp else _project)(tok, w_tok, b_tok)
  q, k, v = jnp.split(qkv, 3, axis=-1)
  shp = q.shape[:-1] + (h, hd)
  q, k, v = q.reshape(shp) * scale, k.reshape(shp), v.reshape(shp)
  o = _attend(q, k, v, lanes)
  wo = attn["out"]["kernel"].reshape(h * hd, -1)
  return o.reshape(o.shape[:-2] + (h * hd,)) @ wo + attn["out"]["bias"]
