"""How well the style feature F_s separates styles (paper Fig. 4, made a number).

On test windows: F_s (the deterministic mixture mean), its 2-D t-SNE for the
picture, and two measures computed on F_s itself, not on the embedding:
the silhouette score of the style labels, and a k-NN style classifier's
accuracy under cross-validation *grouped by clip* (windows of one clip never
sit on both sides of a split, so near-duplicate windows cannot inflate it).
The intervals are t-intervals over clips of the per-window values (each
window's silhouette value, each window's held-out correctness), the features
held fixed (`metrics.summarize`, docs/protocols.md); over several training
seeds, `seed_paired` adds the seed term (`metrics.seed_paired_summary`).
"""
from __future__ import annotations

import numpy as np

from stylepred_jax import metrics


def style_features(predictor, windows_raw: np.ndarray, batch: int = 512) -> np.ndarray:
  import jax
  import jax.numpy as jnp
  m, n = predictor.model, predictor.num_cond
  f = jax.jit(lambda p, x: m.apply({"params": p}, x, method=m.style_feature))
  x = predictor.norm.normalize(windows_raw)[:, -n:]
  return np.concatenate([np.asarray(f(predictor.params, jnp.asarray(x[i:i + batch])))
                         for i in range(0, len(x), batch)])


def separation(features: np.ndarray, labels: np.ndarray, groups: np.ndarray, k: int = 5,
               seed: int = 0) -> tuple[dict, np.ndarray]:
  """Silhouette and grouped-CV k-NN accuracy of `labels` on `features`, with cluster-bootstrap
  CIs over `groups` (clips), and the per-window values behind them, (S, 2): each window's
  silhouette value and whether the fold that held it out classified it correctly."""
  from sklearn.metrics import silhouette_samples
  from sklearn.model_selection import GroupKFold
  from sklearn.neighbors import KNeighborsClassifier
  labels, groups = np.asarray(labels), np.asarray(groups)
  folds = min(5, len(np.unique(groups)))
  correct = np.zeros(len(labels))
  for tr, te in GroupKFold(n_splits=folds).split(features, labels, groups):
    clf = KNeighborsClassifier(n_neighbors=min(k, len(tr))).fit(features[tr], labels[tr])
    correct[te] = clf.predict(features[te]) == labels[te]
  per_window = np.stack([silhouette_samples(features, labels), correct], 1)
  s = metrics.summarize(per_window, (0, 1), groups, seed)
  return ({"silhouette": s["mean"][0], "silhouette_ci95": s["ci95"][0],
           "knn_accuracy": s["mean"][1], "knn_accuracy_ci95": s["ci95"][1],
           "knn_k": k, "knn_folds": folds, "chance": float(np.max(np.bincount(labels)) / len(labels)),
           "n": int(len(labels)), "n_clips": int(len(np.unique(groups)))}, per_window)


def paired(per_window_a: np.ndarray, per_window_b: np.ndarray, groups: np.ndarray,
           seed: int = 0) -> dict:
  """A minus B on the same windows: silhouette and k-NN accuracy differences, t-intervals over
  clips (`seed_paired` with one seed each)."""
  return seed_paired([per_window_a], [per_window_b], groups)


def seed_paired(per_window_a, per_window_b, groups: np.ndarray) -> dict:
  """A minus B over training seeds: lists of (S, 2) per-window values (one per seed, the same
  S windows), the interval covering seed and clip variation (`metrics.seed_paired_summary`),
  and per measure the share of seed pairs (A_i, B_j) in which A's value is the *higher*."""
  a, b = np.stack(per_window_a), np.stack(per_window_b)
  d = metrics.seed_paired_summary(a, b, (0, 1), groups)
  ma, mb = a.mean(1), b.mean(1)
  higher = (ma[:, None] > mb[None, :]).mean((0, 1))
  return {m: {"mean": d["mean"][i], "ci95": d["ci95"][i], "p": None if d["p"] is None else d["p"][i],
              "excludes_zero": d["excludes_zero"][i], "share_a_higher": float(higher[i]),
              "per_seed": (ma[:, i] - mb[:, i]).tolist() if len(ma) == len(mb) else None}
          for i, m in enumerate(("silhouette", "knn_accuracy"))} | {
      "n": d["n"], "n_clusters": d["n_clusters"], "n_seeds": d["n_seeds"]}


def tsne(features: np.ndarray, seed: int = 0) -> np.ndarray:
  from sklearn.manifold import TSNE
  return TSNE(n_components=2, random_state=seed, init="pca",
              perplexity=min(30.0, max(5.0, len(features) / 10))).fit_transform(features)
