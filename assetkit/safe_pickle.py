"""A restricted unpickler for mocap pickles (MoSh/MoSh++ stage-II results).

Only numpy arrays, numpy scalars/dtypes and plain containers can be built; any other global a
pickle names (``os.system``, ``builtins.eval``, chumpy objects, ...) raises
:class:`UnsafePickle` *before* anything is called, so a hostile payload never runs.
Python 2 pickles are read with ``encoding="latin1"`` (numpy's own recommendation, so their
byte strings of array data survive).
"""

from __future__ import annotations

import io
import pickle

from .errors import UnreadableFile, UnsafePickle

# (module, name) pairs whose objects are data, not behaviour. numpy moved its core module to
# numpy._core in 2.0; old pickles say numpy.core.
_ALLOWED = {
    ("numpy.core.multiarray", "_reconstruct"),
    ("numpy._core.multiarray", "_reconstruct"),
    ("numpy.core.multiarray", "scalar"),
    ("numpy._core.multiarray", "scalar"),
    ("numpy", "ndarray"),
    ("numpy", "dtype"),
    ("numpy.core.numeric", "_frombuffer"),
    ("numpy._core.numeric", "_frombuffer"),
    ("builtins", "dict"),
    ("builtins", "list"),
    ("builtins", "tuple"),
    ("builtins", "set"),
    ("builtins", "frozenset"),
    ("builtins", "str"),
    ("builtins", "bytes"),
    ("builtins", "bytearray"),
    ("builtins", "int"),
    ("builtins", "float"),
    ("builtins", "complex"),
    ("builtins", "bool"),
    ("collections", "OrderedDict"),
    # Protocol-2 pickles written by Python 3 encode bytes as _codecs.encode(text, "latin1").
    ("_codecs", "encode"),
    # copyreg._reconstructor(cls, base, state) only calls base.__new__(cls) for an allowed
    # cls, since cls itself went through find_class.
    ("copy_reg", "_reconstructor"),
    ("copyreg", "_reconstructor"),
}


class RestrictedUnpickler(pickle.Unpickler):
    """``pickle.Unpickler`` whose ``find_class`` admits only :data:`_ALLOWED`."""

    def find_class(self, module: str, name: str):
        if (module, name) in _ALLOWED:
            return super().find_class(module, name)
        raise UnsafePickle(
            f"pickle names {module}.{name}, which is not a numpy array or plain container; refused without running it"
        )


def safe_loads(data: bytes, path: str | None = None):
    """Unpickle ``data`` with :class:`RestrictedUnpickler` (latin-1 for Python 2 strings)."""
    try:
        return RestrictedUnpickler(io.BytesIO(data), encoding="latin1").load()
    except UnsafePickle as exc:
        exc.path = path
        raise
    except (
        pickle.UnpicklingError,
        EOFError,
        ValueError,
        TypeError,
        AttributeError,
        IndexError,
        ImportError,
        KeyError,
        MemoryError,
        OverflowError,
    ) as exc:
        raise UnreadableFile(f"not a readable pickle ({type(exc).__name__}: {exc})", path=path) from None
