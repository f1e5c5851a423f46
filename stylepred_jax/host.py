"""Host memory for XLA:CPU executions: reuse it instead of faulting it in afresh (docs/performance.md).

XLA:CPU allocates each execution's temp buffer anew (the paper-size train step:
160 MB). With asynchronous dispatch it does so on a worker thread, whose glibc
arena cannot hold a block that large, so glibc maps it with `mmap` and unmaps
it after: every step then faults its whole temp buffer in again, page by page
(39 k minor faults, ~70 ms of system time a step). `reuse_host_memory` runs
executions on the calling thread (`jax_cpu_enable_async_dispatch=False`) and
tells glibc to serve large blocks from its main heap and keep freed memory
(`mallopt`), so from the second step on the buffer is already mapped.

Process-wide, and only in effect when called before JAX creates its CPU
backend (the dispatch setting is read then); the experiment mains call it
through `config.reuse_host_memory` (`experiment.setup`). It changes no
computation: results are bit-identical either way.

`fuse_multi_output` turns on XLA:CPU's multi-output fusion, which this jaxlib
leaves off: elementwise loops that read the same arrays become one loop with
several outputs (Adam's moments and update: one or two passes over a leaf
instead of four). It changes how float expressions are grouped into loops, so results
differ from the unfused program in the last bits (docs/performance.md,
seventeenth round); `config.multi_output_fusion`.
"""
from __future__ import annotations

import ctypes
import os
import re
import sys

import jax
from absl import logging

_M_TRIM_THRESHOLD, _M_MMAP_MAX = -1, -4     # glibc's mallopt parameters (<malloc.h>)
_KEEP_BYTES = 1 << 30                       # freed memory glibc keeps at the top of its heap

_applied: dict[str, bool] | None = None
_MOF_OPTION = "xla_cpu_use_multi_output_fusion"
_EXTRA = "--xla_backend_extra_options="


def machine() -> str:
  """What the timings ran on: JAX's platform and device count, the host's CPU count and, on
  Linux, the CPU model with its family, model number and vector instruction sets
  (`cpu_features`; e.g. "cpu x1, 2 cpus, AMD EPYC (family 23 model 1; avx avx2 f16c fma)").
  Speed factors against the floor depend on it: the ratio of a machine's matmul rate to its
  memory bandwidth sets how much the non-product work weighs (docs/performance.md, twelfth
  round)."""
  desc = f"{jax.devices()[0].platform} x{jax.device_count()}, {os.cpu_count()} cpus"
  try:
    with open("/proc/cpuinfo") as f:
      text = f.read()
  except OSError:
    return desc
  models = {line.split(":", 1)[1].strip() for line in text.splitlines()
            if line.startswith("model name")}
  feats = cpu_features(text)
  return (desc + (f", {' / '.join(sorted(models))}" if models else "")
          + (f" ({feats})" if feats else ""))


# Instruction-set flags XLA:CPU's code generator can target: x86's vector and FMA
# extensions ("flags"), Arm's SIMD, scalable vectors and matrix extensions ("Features"). A
# model name alone ("AMD EPYC") covers CPUs with and without some of them.
_VECTOR_FLAGS = {"flags": re.compile(r"avx\w*|fma\w*|f16c|amx\w*"),
                 "Features": re.compile(r"asimd\w*|sve\w*|sme\w*|bf16|i8mm")}


def cpu_features(cpuinfo: str) -> str:
  """The first CPU of a /proc/cpuinfo text: "family F model M; " (x86) and its vector
  instruction sets, sorted ("" when it names none). XLA:CPU compiles for the host's
  instruction sets, so they change a run's bits, not only its speed: on an AVX2 machine,
  capping them at AVX (`--xla_cpu_max_isa=AVX`, no FMA) changes the bits of a product and
  of tanh, exp and sigmoid (docs/results.md, "How a number here is made")."""
  fields: dict[str, str] = {}
  for line in cpuinfo.splitlines():
    if not line.strip():
      if fields:
        break                             # the first processor's block only
      continue
    key, sep, value = line.partition(":")
    if sep:
      fields.setdefault(key.strip(), value.strip())
  vec = " ".join(sorted({f for key, pat in _VECTOR_FLAGS.items()
                         for f in fields.get(key, "").split() if pat.fullmatch(f)}))
  where = (f"family {fields['cpu family']} model {fields['model']}"
           if "cpu family" in fields and "model" in fields else "")
  return "; ".join(x for x in (where, vec) if x)


def numerics() -> str:
  """What a run's float rounding depends on, beside its code and config: `machine()`, the jax
  and jaxlib versions and `XLA_FLAGS` (read when the backend starts; `fuse_multi_output`
  sets it). A re-run gives the same bits only where this string is the same
  (docs/results.md, "How a number here is made"); `train_time.json` and compare.md record it."""
  import jaxlib
  flags = os.environ.get("XLA_FLAGS", "").strip() or "none"
  return f"{machine()}; jax {jax.__version__}, jaxlib {jaxlib.__version__}; XLA_FLAGS {flags}"


def _glibc():
  if not sys.platform.startswith("linux"):
    return None
  try:
    libc = ctypes.CDLL(None)
    libc.gnu_get_libc_version                # only glibc has it (not musl)
    return libc
  except (OSError, AttributeError):
    return None


def backend_started() -> bool:
  """Whether JAX has created its backends (after which the dispatch setting is fixed)."""
  try:
    from jax._src import xla_bridge
    return bool(xla_bridge.backends_are_initialized())
  except (ImportError, AttributeError):   # a JAX without the query: assume the worst
    return True


def reuse_host_memory() -> dict[str, bool]:
  """Keep XLA:CPU's temp buffers mapped across executions; returns what took effect.

  `{"heap": glibc now keeps large blocks in its heap, "sync_dispatch": executions
  run on the calling thread}`. Idempotent. Where glibc is absent (macOS, musl)
  or JAX's backend already exists, nothing is changed (both False, logged):
  either part alone leaves the faults.
  """
  global _applied
  if _applied is not None:
    return dict(_applied)
  libc = _glibc()
  if backend_started() or libc is None:
    # Without both parts nothing is gained: async dispatch maps the buffer afresh anyway.
    logging.info("reuse_host_memory: not applied (%s)", "JAX's CPU backend already exists"
                 if libc is not None else "no glibc in this process")
    _applied = {"heap": False, "sync_dispatch": False}
    return dict(_applied)
  heap = libc.mallopt(_M_MMAP_MAX, 0) == 1 and libc.mallopt(_M_TRIM_THRESHOLD, _KEEP_BYTES) == 1
  jax.config.update("jax_cpu_enable_async_dispatch", False)
  _applied = {"heap": bool(heap), "sync_dispatch": True}
  logging.info("reuse_host_memory: CPU dispatch synchronous; glibc keeps large blocks in its "
               "heap (%s)", "applied" if heap else "mallopt refused")
  return dict(_applied)


def fuse_multi_output() -> bool:
  """Turn on XLA:CPU's multi-output fusion for this process; whether it is in effect.

  XLA reads `XLA_FLAGS` once, when JAX creates its backend: this adds the option to
  `--xla_backend_extra_options` there (kept with any options already given) and so
  takes effect only if called before that (else False, logged; the flags are left
  alone, so that JAX's compilation cache, which keys on them, matches what runs).
  Idempotent; other backends ignore the option.
  """
  flags = os.environ.get("XLA_FLAGS", "").split()
  extra = [f for f in flags if f.startswith(_EXTRA)]
  present = any(_MOF_OPTION in f[len(_EXTRA):].split(",") for f in extra)
  if backend_started():
    if not present:
      logging.info("fuse_multi_output: not applied (JAX's backend already exists)")
    return present
  if present:
    return True
  options = [o for f in extra for o in f[len(_EXTRA):].split(",") if o] + [_MOF_OPTION]
  flags = [f for f in flags if not f.startswith(_EXTRA)] + [_EXTRA + ",".join(options)]
  os.environ["XLA_FLAGS"] = " ".join(flags)
  logging.info("fuse_multi_output: XLA:CPU multi-output fusion on (XLA_FLAGS=%s)",
               os.environ["XLA_FLAGS"])
  return True
