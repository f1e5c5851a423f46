"""The command-line tools (`stylepred-train`, ...; `python -m experiments.<name>` from a clone)."""
