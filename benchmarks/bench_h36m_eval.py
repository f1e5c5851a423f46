"""Human3.6M loading and SRNN-protocol evaluation times.

  python benchmarks/bench_h36m_eval.py --root=/path/to/h3.6m/dataset [--lstm_hidden 1024]

Prints: cold load of every file (text parse, cache off), first load through
an empty cache (parse + write), cached load, and the 8-seed evaluation of all
available actions for the paper-size model (random weights: the time does not
depend on them) and zero-velocity, first call (compile) and warm.
"""
from __future__ import annotations

import argparse
import tempfile
import time

import jax

from configs import h36m as h36m_config
from stylepred_jax import evaluation
from stylepred_jax.data import h36m
from stylepred_jax.models.baselines import ZeroVelocity
from stylepred_jax.rollout import make_predict_fn
from stylepred_jax.trainer import setup
from stylepred_jax.train import create_train_state, make_optimizer


def main():
  ap = argparse.ArgumentParser()
  ap.add_argument("--root", required=True)
  ap.add_argument("--lstm_hidden", type=int, default=1024)
  ap.add_argument("--num", type=int, default=8)
  args = ap.parse_args()
  subjects = (1, 5, 6, 7, 8, 9, 11)

  t = time.perf_counter()
  seqs, missing = h36m.load_sequences(args.root, subjects, h36m.ACTIONS, cache_dir=None)
  cold = time.perf_counter() - t
  with tempfile.TemporaryDirectory() as cache:
    t = time.perf_counter()
    h36m.load_sequences(args.root, subjects, h36m.ACTIONS, cache_dir=cache)
    first = time.perf_counter() - t
    t = time.perf_counter()
    h36m.load_sequences(args.root, subjects, h36m.ACTIONS, cache_dir=cache)
    cached = time.perf_counter() - t

    c = h36m_config.get_config()
    c.data.root = args.root
    c.data.cache_dir = cache
    c.model.lstm_hidden = args.lstm_hidden
    exp = setup(c)
    state = create_train_state(exp.model, jax.random.PRNGKey(0),
                               jax.numpy.zeros((1, exp.model.num_cond, exp.layout.dim)),
                               make_optimizer(c.train, 1000))
    methods = {"stylepred": (make_predict_fn(exp.model), state.params),
               "zero_velocity": (make_predict_fn(ZeroVelocity(exp.layout)), {})}
    times = []
    for _ in range(3):
      t = time.perf_counter()
      res = evaluation.evaluate_h36m(methods, exp.dataset, exp.norm, c.data, c.eval, args.num)
      times.append(time.perf_counter() - t)
  n_actions = len(res["methods"]["stylepred"])
  print(f"files: {len(seqs)} loaded, {len(missing)} missing")
  print(f"load : cold text parse {cold:.1f} s, parse + cache write {first:.1f} s, cached {cached:.2f} s")
  print(f"eval : srnn{args.num}, {n_actions} actions x {args.num} windows, paper-size model "
        f"(lstm {args.lstm_hidden}) + zero-velocity: first call {times[0]:.2f} s (compile), "
        f"warm {min(times[1:]):.2f} s")


if __name__ == "__main__":
  main()
