"""``python -m envcomplex.labels``."""

from __future__ import annotations

from envcomplex.labels.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
