"""How well the style feature F_s separates styles (paper Fig. 4, made a number).

On test windows: F_s (the deterministic mixture mean), its 2-D t-SNE for the
picture, and two measures computed on F_s itself, not on the embedding:
the silhouette score of the style labels, and a k-NN style classifier's
accuracy under cross-validation *grouped by clip* (windows of one clip never
sit on both sides of a split, so near-duplicate windows cannot inflate it).
"""
from __future__ import annotations

import numpy as np


def style_features(predictor, windows_raw: np.ndarray, batch: int = 512) -> np.ndarray:
  import jax
  import jax.numpy as jnp
  m, n = predictor.model, predictor.num_cond
  f = jax.jit(lambda p, x: m.apply({"params": p}, x, method=m.style_feature))
  x = predictor.norm.normalize(windows_raw)[:, -n:]
  return np.concatenate([np.asarray(f(predictor.params, jnp.asarray(x[i:i + batch])))
                         for i in range(0, len(x), batch)])


def separation(features: np.ndarray, labels: np.ndarray, groups: np.ndarray, k: int = 5,
               seed: int = 0) -> dict:
  from sklearn.metrics import silhouette_score
  from sklearn.model_selection import GroupKFold
  from sklearn.neighbors import KNeighborsClassifier
  labels, groups = np.asarray(labels), np.asarray(groups)
  folds = min(5, len(np.unique(groups)))
  accs = []
  for tr, te in GroupKFold(n_splits=folds).split(features, labels, groups):
    clf = KNeighborsClassifier(n_neighbors=min(k, len(tr))).fit(features[tr], labels[tr])
    accs.append(float((clf.predict(features[te]) == labels[te]).mean()))
  return {"silhouette": float(silhouette_score(features, labels)),
          "knn_accuracy": float(np.mean(accs)), "knn_k": k, "knn_folds": folds,
          "chance": float(np.max(np.bincount(labels)) / len(labels)),
          "n": int(len(labels)), "n_clips": int(len(np.unique(groups)))}


def tsne(features: np.ndarray, seed: int = 0) -> np.ndarray:
  from sklearn.manifold import TSNE
  return TSNE(n_components=2, random_state=seed, init="pca",
              perplexity=min(30.0, max(5.0, len(features) / 10))).fit_transform(features)
