"""Data parallelism with JAX's own engine (docs/scaling.md): a `Mesh` over devices.

`config.mesh.data` devices on one "data" axis (0: all devices). Params and
optimiser state are replicated; batches are sharded on their leading axis;
the train step is the same jitted function, given in/out shardings. The
global batch is `train.batch_size` whatever the device count, and the random
numbers (scheduled-sampling coins, latent noise) are drawn for the global
batch, so 1 and 8 devices run the same experiment.

Multi-host: `initialize_multihost()` calls `jax.distributed.initialize()`;
each process then feeds its slice of the global batch
(`jax.make_array_from_process_local_data`), and only process 0 writes.
"""
from __future__ import annotations

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec as P

from stylepred_jax.errors import ConfigError


def make_mesh(num_data: int) -> Mesh:
  """A 1-D mesh of `num_data` devices (0: all) on the axis "data"."""
  devices = jax.devices()
  n = len(devices) if int(num_data) == 0 else int(num_data)
  if n < 1 or n > len(devices):
    raise ConfigError(f"config.mesh.data={num_data}: {len(devices)} devices are available")
  return Mesh(np.asarray(devices[:n]), ("data",))


def check_divides(batch: int, mesh: Mesh, key: str = "train.batch_size") -> None:
  n = mesh.devices.size
  if batch % n:
    raise ConfigError(f"config.{key}={batch} does not divide evenly over the mesh's {n} devices "
                      f"(config.mesh.data); the global batch must be a multiple of {n}")


def replicated(mesh: Mesh) -> NamedSharding:
  return NamedSharding(mesh, P())


def batch_sharded(mesh: Mesh) -> NamedSharding:
  return NamedSharding(mesh, P("data"))


def describe(mesh: Mesh) -> str:
  return f"devices: {mesh.devices.size} (data), {jax.process_count()} process(es)"


def put_batch(batch: dict, mesh: Mesh) -> dict:
  """A host batch (the global batch, or this process's slice on multi-host) -> global arrays."""
  sh = batch_sharded(mesh)
  if jax.process_count() == 1:
    return jax.device_put(batch, sh)
  return {k: jax.make_array_from_process_local_data(sh, v) for k, v in batch.items()}


def process_slice(batch: dict) -> dict:
  """This process's rows of the global batch (all of it on one host)."""
  n, i = jax.process_count(), jax.process_index()
  if n == 1:
    return batch
  return {k: v[len(v) * i // n:len(v) * (i + 1) // n] for k, v in batch.items()}


def is_writer() -> bool:
  """Only process 0 writes results and logs."""
  return jax.process_index() == 0


def initialize_multihost() -> None:
  """`jax.distributed.initialize()` with the coordinator from the usual environment variables
  (JAX_COORDINATOR_ADDRESS, JAX_NUM_PROCESSES, JAX_PROCESS_ID, or a cluster's own)."""
  import os
  if os.environ.get("JAX_PLATFORMS", "cpu").startswith("cpu"):
    # Cross-process collectives on CPU devices go through gloo.
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
  kw = {}
  if "JAX_COORDINATOR_ADDRESS" in os.environ:
    kw = dict(coordinator_address=os.environ["JAX_COORDINATOR_ADDRESS"],
              num_processes=int(os.environ["JAX_NUM_PROCESSES"]),
              process_id=int(os.environ["JAX_PROCESS_ID"]))
  jax.distributed.initialize(**kw)
