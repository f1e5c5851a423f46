"""`python -m experiments.sample` = `stylepred-sample`: see `stylepred_jax/cli/sample.py`."""
from stylepred_jax.cli.sample import main

if __name__ == "__main__":
  main()
