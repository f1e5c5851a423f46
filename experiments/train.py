"""`python -m experiments.train` = `stylepred-train`: see `stylepred_jax/cli/train.py`."""
from stylepred_jax.cli.train import main

if __name__ == "__main__":
  main()
