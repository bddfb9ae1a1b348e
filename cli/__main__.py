"""`python -m llara_data_cli`: the `llara-data` command without its console script."""

from llara_data_cli import console

if __name__ == "__main__":  # not when merely imported (e.g. by a walk over every module)
    raise SystemExit(console())
