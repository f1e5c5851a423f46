import json
import os

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from stylepred_jax import trainer
from stylepred_jax.train import create_train_state, make_optimizer, make_train_step, teacher_probability


def _state_and_step(exp, spe=10):
  c = exp.config
  tx = make_optimizer(c.train, spe)
  x = jnp.zeros((1, exp.model.num_cond, exp.layout.dim))
  return create_train_state(exp.model, jax.random.PRNGKey(0), x, tx), make_train_step(exp.model, c.train, spe)


def test_train_step_metrics_and_single_trace(smoke):
  exp = trainer.setup(smoke)
  sampler = trainer.make_sampler(exp)
  state, step = _state_and_step(exp)
  rng = jax.random.PRNGKey(1)
  for i in range(3):
    state, m = step(state, sampler.batch(i), rng)
  assert step._cache_size() == 1  # compiled once: no retrace after the first step
  for k in ("loss", "l_pre", "l_recon", "l_smooth", "l_kl", "grad_norm", "param_norm",
            "learning_rate", "p_teacher"):
    assert np.isfinite(float(m[k])), k
  assert int(state.step) == 3


def test_teacher_probability_schedule(smoke):
  t = smoke.train
  spe = 10
  assert float(teacher_probability(0, t, spe)) == 1.0
  assert float(teacher_probability(25, t, spe)) == pytest.approx(0.95)
  assert float(teacher_probability(10**6, t, spe)) == 0.0


def test_learns_on_small_synthetic_data(smoke):
  """A short run beats zero-velocity at one-step prediction on unseen windows."""
  smoke.train.unroll = 2
  smoke.train.batch_size = 16
  exp = trainer.setup(smoke)
  sampler = trainer.make_sampler(exp)
  state, step = _state_and_step(exp, spe=1000)
  rng = jax.random.PRNGKey(0)
  n = exp.model.num_cond

  def one_step_errors(params, frames):
    pred = exp.model.apply({"params": params}, frames[:, :n])["pred"]
    return (float(jnp.mean(jnp.sum((pred - frames[:, n]) ** 2, -1))),
            float(jnp.mean(jnp.sum((frames[:, n - 1] - frames[:, n]) ** 2, -1))))

  held_out = jnp.asarray(sampler.batch(10**6)["frames"])  # a far-away epoch's batch
  before, zero_vel = one_step_errors(state.params, held_out)
  for i in range(150):
    state, m = step(state, sampler.batch(i), rng)
  after, _ = one_step_errors(state.params, held_out)
  assert before > 0.7 * zero_vel          # starts near zero-velocity (residual init)
  assert after < 0.5 * zero_vel, (before, after, zero_vel)


def test_resume_equals_uninterrupted(smoke, tmp_path):
  exp = trainer.setup(smoke)
  full = trainer.train(exp, str(tmp_path / "a"))
  trainer.train(exp, str(tmp_path / "b"), stop_after=3)     # "killed" after step 3
  steps = sorted(int(d) for d in os.listdir(tmp_path / "b" / "checkpoints") if d.isdigit())
  assert steps == [3]
  resumed = trainer.train(exp, str(tmp_path / "b"))
  assert int(resumed.step) == int(full.step) == smoke.train.num_steps
  chex.assert_trees_all_close(resumed.params, full.params, rtol=0, atol=0)
  chex.assert_trees_all_close(resumed.opt_state, full.opt_state, rtol=0, atol=0)


def test_train_and_evaluate_writes_results(smoke, tmp_path):
  res = trainer.train_and_evaluate(smoke, str(tmp_path))
  with open(tmp_path / "eval" / "results.json") as f:
    saved = json.load(f)
  assert saved["dataset"] == "synthetic"
  assert saved["horizons_ms"] == [80, 160, 320, 400, 560, 1000]
  for name in ("stylepred", "zero_velocity"):
    m = saved["methods"][name]
    assert len(m["mean"]) == 6 and len(m["ci95"]) == 6 and m["n"] == 7 * 4
    assert all(lo <= mu <= hi for mu, (lo, hi) in zip(m["mean"], m["ci95"]))
  md = (tmp_path / "eval" / "results.md").read_text()
  assert "| zero_velocity |" in md and "1000 ms" in md
  # Re-evaluating the checkpoint gives the same numbers.
  again = trainer.evaluate(trainer.setup(smoke), str(tmp_path))
  np.testing.assert_allclose(again["methods"]["stylepred"]["mean"], res["methods"]["stylepred"]["mean"])


@pytest.mark.parametrize("key,value,match", [
    ("model.num_cond", 1, r"config\.model\.num_cond"),
    ("data.name", "nope", r"config\.data\.name"),
    ("eval.horizon", 0, r"config\.eval\.horizon"),
    ("model.name", "lstm3lr", r"config\.model\.name"),
    ("data.layout.num_joints", 20, r"config\.data\.layout\.num_joints=20"),
    ("data.layout.dim", 99, r"config\.data\.layout\.dim=99"),
    ("model.encoder", "cnn", r"config\.model\.encoder"),
])
def test_bad_configs_fail_at_start_naming_the_key(smoke, key, value, match):
  node = smoke
  *path, last = key.split(".")
  for p in path:
    node = node[p]
  node[last] = value
  with pytest.raises(ValueError, match=match):
    trainer.setup(smoke)
