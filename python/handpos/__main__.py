"""``python -m handpos``: the same command as ``handpos``."""

from handpos.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
