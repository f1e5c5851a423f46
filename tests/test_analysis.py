"""Table 1 analysis (NPSS between halves) and the style-space separation measures."""
import importlib.util

import numpy as np
import pytest

from stylepred_jax import analysis


def test_npss_between_halves_orders_sets_by_spread():
  rng = np.random.default_rng(0)
  t = np.linspace(0, 4 * np.pi, 60)[None, :, None]
  same = np.sin(t * np.ones((40, 1, 6))) + 0.01 * rng.normal(size=(40, 60, 6))
  mixed = np.sin(t * rng.uniform(0.5, 3.0, size=(40, 1, 6))) + 0.01 * rng.normal(size=(40, 60, 6))
  a, sa, va = analysis.npss_between_halves(same, repeats=5, seed=1)
  b, sb, vb = analysis.npss_between_halves(mixed, repeats=5, seed=1)
  assert len(va) == 5 and a < b
  clips = [np.zeros((70, 3)), np.ones((75, 3)), np.ones((10, 3))]
  w = analysis.draw_sequences(clips, 8, 60, seed=0, labels=[0, 1, 1], only_label=1)
  assert w.shape == (8, 60, 3) and (w == 1).all()
  with pytest.raises(ValueError, match="no clip has 80 frames"):
    analysis.draw_sequences(clips, 2, 80, seed=0)


@pytest.mark.skipif(importlib.util.find_spec("sklearn") is None, reason="needs the viz extra (scikit-learn)")
def test_style_separation_measures_on_features_not_embedding():
  from stylepred_jax import style_space
  rng = np.random.default_rng(0)
  labels = np.repeat(np.arange(4), 30)
  groups = np.repeat(np.arange(12), 10)                     # 3 clips per style
  sep = rng.normal(size=(4, 8))[labels] * 5 + rng.normal(size=(120, 8))
  noise = rng.normal(size=(120, 8))
  (good, pg), (bad, pb) = style_space.separation(sep, labels, groups), style_space.separation(noise, labels, groups)
  assert good["silhouette"] > 0.3 > bad["silhouette"]
  assert good["knn_accuracy"] > 0.9 and bad["knn_accuracy"] < 0.5
  assert good["n_clips"] == 12 and good["chance"] == 0.25
  from sklearn.metrics import silhouette_score
  assert abs(good["silhouette"] - silhouette_score(sep, labels)) < 1e-9   # mean of the per-window values
  lo, hi = good["knn_accuracy_ci95"]
  assert lo <= good["knn_accuracy"] <= hi
  d = style_space.paired(pg, pb, groups)
  assert d["silhouette"]["excludes_zero"] and d["silhouette"]["mean"] > 0.3
  assert d["knn_accuracy"]["excludes_zero"] and d["n_clusters"] == 12
  same = style_space.paired(pg, pg, groups)
  assert same["silhouette"]["mean"] == 0 and not same["knn_accuracy"]["excludes_zero"]
  # Over seeds: three "seeds" of each space (fresh noise), the seed term added.
  spaces = [style_space.separation(rng.normal(size=(4, 8))[labels] * 5 + rng.normal(size=(120, 8)),
                                   labels, groups)[1] for _ in range(3)]
  noises = [style_space.separation(rng.normal(size=(120, 8)), labels, groups)[1] for _ in range(3)]
  s = style_space.seed_paired(spaces, noises, groups)
  assert s["n_seeds"] == [3, 3] and s["n_clusters"] == 12
  assert s["silhouette"]["excludes_zero"] and s["silhouette"]["share_a_higher"] == 1.0
  assert np.allclose(np.mean(s["silhouette"]["per_seed"]), s["silhouette"]["mean"])
  one = style_space.seed_paired([pg], [pb], groups)
  assert np.allclose(one["silhouette"]["mean"], d["silhouette"]["mean"])
  assert np.allclose(one["silhouette"]["ci95"], d["silhouette"]["ci95"])


def test_table1_orders_sets_by_spread_and_reports_its_sensitivity():
  """`analysis.table1` on synthetic motion: one style < stylized walking < all styles."""
  from stylepred_jax.data import synthetic
  import ml_collections
  cfg = ml_collections.ConfigDict(dict(seed=0, clips_per_style=3, min_frames=150, max_frames=160,
                                       fps=25.0, split_seed=0, styles=()))
  ds = synthetic.build(cfg)
  clips, labels = ds.clips["train"], ds.labels["train"]
  data = analysis.Table1Data(clips, labels, 0, ds.layout,
                             [c for c, l in zip(clips, labels) if l in (0, 1)], ds.layout)
  out = analysis.table1(data, "style 0", num=12, length=60, repeats=3, seed=0)
  rows = out["rows"]
  assert rows["h36m_single_action"]["mean"] < rows["h36m_all_actions"]["mean"]
  assert set(out["sensitivity"]) == {"h36m_single_action", "h36m_all_actions", "stylized_walking"}
  assert "euler, |FFT|^2, 25 Hz" in out["sensitivity"]["stylized_walking"]
  md = analysis.table1_markdown(out)
  assert md.startswith("| set | NPSS (here) | paper |") and "Sensitivity" in md
