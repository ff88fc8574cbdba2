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

The allowed callables are called only as the pickles numpy and Python write call them,
so that no call allocates memory from a number in the file (a 49-byte pickle calling
``bytearray(10**9)`` would take a gigabyte): ``bytes``/``bytearray`` of bytes, text or a
list (never of a count), ``_reconstruct`` of an empty array (its data comes with the
pickle's state and must match its shape), ``scalar`` with exactly its item's bytes,
``_codecs.encode`` to Latin-1 only, and ``numpy.ndarray`` only as ``_reconstruct``'s type.
"""

from __future__ import annotations

import io
import pickle
from pathlib import Path
from typing import Any, Callable, Union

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


class _RefusedCall(Exception):
    """An allowed callable called with arguments no info pickle uses (they would allocate)."""


class _NdarrayType:
    """``numpy.ndarray`` as a pickle names it: only ever the type ``_reconstruct`` builds;
    calling it (``ndarray(shape)`` allocates the whole shape) is refused."""

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        raise _RefusedCall("numpy.ndarray(...) directly (it would allocate the array from its shape)")


_NDARRAY = _NdarrayType()
_SEQUENCES = (bytes, bytearray, str, list, tuple)


def _byte_string(kind: type) -> Callable[..., Any]:
    def make(*args: Any) -> Any:
        if args and not isinstance(args[0], _SEQUENCES):  # bytes(n) / bytearray(n): n zero bytes
            raise _RefusedCall(f"{kind.__name__}() of a {type(args[0]).__name__} (it would allocate from a number)")
        return kind(*args)
    return make


def _guarded_reconstruct(original: Callable[..., Any]) -> Callable[..., Any]:
    def reconstruct(subtype: Any, shape: Any, dtype: Any) -> Any:
        import numpy as np

        if subtype is not _NDARRAY:
            raise _RefusedCall("_reconstruct of a type other than numpy.ndarray")
        dims = shape if isinstance(shape, tuple) else (shape,)
        if not all(isinstance(d, int) and d >= 0 for d in dims) or int(np.prod(dims, dtype=object)) > 1:
            raise _RefusedCall(f"_reconstruct of shape {shape!r} (numpy pickles an empty array and its data)")
        return original(np.ndarray, shape, dtype)
    return reconstruct


def _guarded_scalar(original: Callable[..., Any]) -> Callable[..., Any]:
    def scalar(dtype: Any, *obj: Any) -> Any:
        import numpy as np

        if not isinstance(dtype, np.dtype):
            raise _RefusedCall("scalar of something other than a dtype")
        if not dtype.hasobject and not (len(obj) == 1 and isinstance(obj[0], (bytes, str))
                                        and len(obj[0]) == dtype.itemsize):
            raise _RefusedCall(f"scalar of {dtype} without exactly its {dtype.itemsize} bytes")
        return original(dtype, *obj)
    return scalar


def _latin1_encode(text: Any, encoding: str = "utf-8", *rest: Any) -> bytes:
    """``_codecs.encode`` as protocol-2 pickles use it for ``bytes``: Latin-1 text to bytes."""
    import codecs

    if not isinstance(text, str) or encoding.lower().replace("_", "-") not in ("latin1", "latin-1") or rest:
        raise _RefusedCall(f"_codecs.encode to {encoding!r} (only Latin-1 text is how bytes are pickled)")
    return codecs.encode(text, "latin-1")


class RestrictedUnpickler(pickle.Unpickler):
    """``pickle.Unpickler`` whose ``find_class`` allows only :data:`ALLOWED_GLOBALS`, each
    as the guarded callable the module doc describes."""

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) not in ALLOWED_GLOBALS:
            raise _RefusedGlobal(module, name)
        if (module, name) == ("numpy", "ndarray"):
            return _NDARRAY
        if (module, name) == ("_codecs", "encode"):
            return _latin1_encode
        found = super().find_class(module, name)
        if name in ("bytes", "bytearray") and module == "builtins":
            return _byte_string(found)
        if name == "_reconstruct":
            return _guarded_reconstruct(found)
        if name == "scalar":
            return _guarded_scalar(found)
        return found


def loads_restricted(data: bytes, path: PathLike = "<bytes>") -> Any:
    """Unpickle ``data`` with :class:`RestrictedUnpickler`; errors name ``path``."""
    try:
        return RestrictedUnpickler(io.BytesIO(data), encoding="latin1").load()
    except _RefusedGlobal as e:
        raise InputError(f"pickle refers to '{e.qualified}', which is not allowed (only numpy arrays and "
                         f"builtin containers are loaded from info pickles)", path) from None
    except _RefusedCall as e:
        raise InputError(f"refused: the pickle calls {e}; an info pickle holds only arrays and containers",
                         path) from None
    except (pickle.UnpicklingError, EOFError, ValueError, TypeError, AttributeError, IndexError,
            KeyError, UnicodeDecodeError, MemoryError) as e:
        raise InputError(f"not a readable info pickle: {type(e).__name__}: {e}", path) from None


def load_restricted(path: PathLike) -> Any:
    """Read and unpickle the file ``path`` with :class:`RestrictedUnpickler`."""
    path = Path(path)
    data = read_bytes_file(path, "info pickle")
    return loads_restricted(data, path)
