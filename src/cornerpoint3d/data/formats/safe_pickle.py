"""Reading dataset "info" pickles without running arbitrary code.

OpenPCDet and mmdetection3d store their dataset indexes (``*_infos_*.pkl``) as
pickles of plain containers and numpy arrays. A pickle can name any importable
callable, so loading one with ``pickle.load`` runs whatever it names. This
unpickler resolves only:

- numpy array and scalar reconstruction (``numpy.core.multiarray._reconstruct``,
  ``numpy.core.multiarray.scalar`` and their ``numpy._core`` names, ``numpy.ndarray``,
  ``numpy.dtype``);
- builtin containers and atoms (``dict``, ``list``, ``tuple``, ``set``,
  ``frozenset``, ``str``, ``bytes``, ``bytearray``, ``int``, ``float``, ``bool``,
  ``complex``) and ``collections.OrderedDict``;
- ``_codecs.encode`` (how protocol-2 pickles store ``bytes``).

Anything else is refused with an :class:`~cornerpoint3d.errors.InputError`
naming the file and the refused global; so is a corrupt or truncated pickle.
"""

from __future__ import annotations

import io
import pickle
from pathlib import Path
from typing import Any, Union

from cornerpoint3d.errors import InputError
from cornerpoint3d.io_utils import read_bytes_file

PathLike = Union[str, Path]

ALLOWED_GLOBALS = frozenset({
    ("numpy.core.multiarray", "_reconstruct"), ("numpy._core.multiarray", "_reconstruct"),
    ("numpy.core.multiarray", "scalar"), ("numpy._core.multiarray", "scalar"),
    ("numpy", "ndarray"), ("numpy", "dtype"),
    ("builtins", "dict"), ("builtins", "list"), ("builtins", "tuple"), ("builtins", "set"),
    ("builtins", "frozenset"), ("builtins", "str"), ("builtins", "bytes"), ("builtins", "bytearray"),
    ("builtins", "int"), ("builtins", "float"), ("builtins", "bool"), ("builtins", "complex"),
    ("collections", "OrderedDict"), ("_codecs", "encode"),
})


class _RefusedGlobal(Exception):
    def __init__(self, module: str, name: str):
        super().__init__(f"{module}.{name}")
        self.qualified = f"{module}.{name}"


class RestrictedUnpickler(pickle.Unpickler):
    """``pickle.Unpickler`` whose ``find_class`` allows only :data:`ALLOWED_GLOBALS`."""

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) not in ALLOWED_GLOBALS:
            raise _RefusedGlobal(module, name)
        return super().find_class(module, name)


def loads_restricted(data: bytes, path: PathLike = "<bytes>") -> Any:
    """Unpickle ``data`` with :class:`RestrictedUnpickler`; errors name ``path``."""
    try:
        return RestrictedUnpickler(io.BytesIO(data), encoding="latin1").load()
    except _RefusedGlobal as e:
        raise InputError(f"pickle refers to '{e.qualified}', which is not allowed (only numpy arrays and "
                         f"builtin containers are loaded from info pickles)", path) from None
    except (pickle.UnpicklingError, EOFError, ValueError, TypeError, AttributeError, IndexError,
            KeyError, UnicodeDecodeError, MemoryError) as e:
        raise InputError(f"not a readable info pickle: {type(e).__name__}: {e}", path) from None


def load_restricted(path: PathLike) -> Any:
    """Read and unpickle the file ``path`` with :class:`RestrictedUnpickler`."""
    path = Path(path)
    data = read_bytes_file(path, "info pickle")
    return loads_restricted(data, path)
