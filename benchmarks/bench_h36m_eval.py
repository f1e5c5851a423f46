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

from stylepred_jax.configs import h36m as h36m_config
from stylepred_jax.evaluation import evaluate_sets, get_protocol
from stylepred_jax.data import h36m
from stylepred_jax.models.baselines import ZeroVelocity
from stylepred_jax.rollout import make_predict_fn
from stylepred_jax.experiment import setup
from stylepred_jax.train_step import RunLength, create_train_state, make_optimizer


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
                               make_optimizer(c.train, RunLength(1, 1)))
    methods = {"stylepred": (make_predict_fn(exp.model), state.params),
               "zero_velocity": (make_predict_fn(ZeroVelocity(exp.layout)), {})}
    c.eval.srnn_windows = (args.num,)
    sets = get_protocol("srnn")(exp.dataset, c, "test")
    times = []
    for _ in range(3):
      t = time.perf_counter()
      res, _ = evaluate_sets(methods, sets, exp.norm, exp.dataset.layout, int(c.eval.batch_size), 0)
      times.append(time.perf_counter() - t)
  n_actions = len(res[f"srnn{args.num}"]["labels"]) - 1
  print(f"files: {len(seqs)} loaded, {len(missing)} missing")
  print(f"load : cold text parse {cold:.1f} s, parse + cache write {first:.1f} s, cached {cached:.2f} s")
  print(f"eval : srnn{args.num}, {n_actions} actions x {args.num} windows, paper-size model "
        f"(lstm {args.lstm_hidden}) + zero-velocity: first call {times[0]:.2f} s (compile), "
        f"warm {min(times[1:]):.2f} s")


if __name__ == "__main__":
  main()
