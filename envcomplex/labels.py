"""``python -m envcomplex.labels``: write a labels template, or check a labels file.

The command lives in :mod:`envcomplex.data.labels`; this module is its entry point.
"""

from __future__ import annotations

from envcomplex.data.labels import main

__all__ = ["main"]

if __name__ == "__main__":
    raise SystemExit(main())
