"""Multi-future sampling from the GMM latent."""
import json

import chex
import jax
import jax.numpy as jnp
import numpy as np

from stylepred_jax import sample
from stylepred_jax.configs.base import get_base_config
from stylepred_jax.layout import paper_layout
from stylepred_jax.models import build_model

from conftest import run_experiment


def test_sample_futures_shapes_diversity_and_temperature():
  cfg = get_base_config()
  cfg.model.lstm_hidden = 16
  layout = paper_layout([f"j{i}" for i in range(6)])
  model = build_model(cfg.model, layout)
  params = model.init(jax.random.PRNGKey(0), jnp.zeros((1, 5, layout.dim)))["params"]
  # Larger GMM means so components differ visibly.
  params = jax.tree_util.tree_map(lambda p: p * 3.0, params)
  seeds = jax.random.normal(jax.random.PRNGKey(1), (3, 7, layout.dim))
  s = sample.sample_futures(model, params, seeds, 6, 5, jax.random.PRNGKey(2))
  chex.assert_shape(s, (5, 3, 6, layout.dim))
  assert sample.apd(np.asarray(s)).min() > 0
  same = sample.sample_futures(model, params, seeds, 6, 5, jax.random.PRNGKey(2),
                               weight_temperature=1e-6, sigma_temperature=0.0)
  np.testing.assert_allclose(sample.apd(np.asarray(same)), 0.0, atol=1e-6)
  again = sample.sample_futures(model, params, seeds, 6, 5, jax.random.PRNGKey(2))
  np.testing.assert_array_equal(np.asarray(s), np.asarray(again))     # seeded
  assert sample._sample._cache_size() == 2                           # jitted: one trace per model


def test_experiments_sample_on_the_smoke_config(smoke_workdir):
  w = smoke_workdir
  out = run_experiment("sample", f"--workdir={w}", "--num_samples=4", "--windows_per_label=2")
  assert out.returncode == 0, out.stderr[-2000:]
  res = json.load(open(w / "samples" / "samples.json"))
  assert len(res["best_of_s"]["mean"]) == 6 and res["apd_diversity_rad"] > 0
  assert res["best_of_s"]["n"] == 14 and res["best_of_s"]["n_clusters"] == 7
  assert all(b <= m + 1e-9 for b, m in zip(res["best_of_s"]["mean"], res["mean_of_s"]["mean"]))
  import importlib.util
  if importlib.util.find_spec("matplotlib") is not None:            # the viz extra
    assert (w / "samples" / "fan.png").is_file()
  fan = open(w / "samples" / "fan.csv").read().splitlines()
  assert fan[1].split(",")[:5] == ["frame", "past", "ground_truth", "deterministic", "sample_0"]
  assert len(fan) == 2 + 10 + 25 and all(len(l.split(",")) == 4 + 4 for l in fan[1:])
  with np.load(w / "samples" / "samples.npz", allow_pickle=False) as z:
    assert z["samples"].shape == (4, 14, 25, 51)


def test_apd_is_the_mean_pairwise_distance_and_wrap_aware():
  rng = np.random.default_rng(0)
  s = rng.normal(size=(4, 3, 5, 2))
  loop = np.array([np.mean([np.linalg.norm(s[i, b] - s[j, b]) for i in range(4) for j in range(4) if i != j])
                   for b in range(3)])
  np.testing.assert_allclose(sample.apd(s), loop, rtol=1e-12)
  near_pi = np.stack([np.full((1, 2, 1), np.pi - 0.01), np.full((1, 2, 1), -np.pi + 0.01)])
  np.testing.assert_allclose(sample.apd(near_pi, wrap=True), 0.02 * np.sqrt(2), rtol=1e-9)
  assert sample.apd(near_pi)[0] > 8                                 # without wrap: a 2 pi artefact
