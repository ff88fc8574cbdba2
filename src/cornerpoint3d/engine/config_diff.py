"""Where two plain-data configs first differ: the one line a refusal names (a resumed run whose
config changed, a ``train.init_from`` checkpoint of another first stage)."""

from __future__ import annotations

from typing import Any, Optional


def first_difference(a: Any, b: Any, prefix: str = "") -> Optional[str]:
    """The dotted key where two plain-data configs first differ, or ``None``."""
    if isinstance(a, dict) and isinstance(b, dict):
        for key in list(a) + [k for k in b if k not in a]:
            if key not in a or key not in b:
                return f"{prefix}{key}"
            found = first_difference(a[key], b[key], f"{prefix}{key}.")
            if found:
                return found
        return None
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        if len(a) != len(b):
            return prefix.rstrip(".") or "<root>"
        for i, (x, y) in enumerate(zip(a, b)):
            found = first_difference(x, y, f"{prefix.rstrip('.')}[{i}].")
            if found:
                return found
        return None
    return None if a == b else (prefix.rstrip(".") or "<root>")
