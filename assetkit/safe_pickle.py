"""A restricted unpickler for mocap pickles (MoSh/MoSh++ stage-II results).

Only numpy arrays, numpy scalars/dtypes and plain containers are built for real. Any other
global a pickle names is never imported: it becomes an inert placeholder class
(:class:`Placeholder`), so

- an *object* of such a class (built by ``NEWOBJ`` or ``copyreg._reconstructor`` then given its
  state, as MoSh++'s pickled OmegaConf configuration is) loads as an empty placeholder
  instance, its state dropped; callers refuse it where they need real data
  (:func:`placeholder_name`);
- a *call* of such a global (``REDUCE``: ``os.system(...)``, ``builtins.eval(...)``, ...)
  raises :class:`UnsafePickle` instead of calling anything, so a hostile payload never runs.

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


class _PlaceholderMeta(type):
    """Metaclass of placeholders: calling one (a pickled function or constructor call) refuses."""

    pickled_as: str

    def __call__(cls, *args, **kwargs):
        raise UnsafePickle(
            f"pickle names {cls.pickled_as}, which is not a numpy array or plain container; refused without running it"
        )


class Placeholder(metaclass=_PlaceholderMeta):
    """An object of a class outside the allow-list: nothing imported, no state kept, no methods
    of the original run. ``pickled_as`` is the original ``module.name``."""

    pickled_as = "?"

    def __new__(cls, *args, **kwargs):
        return object.__new__(cls)  # NEWOBJ passes the class's __getnewargs__; ignored

    def __setstate__(self, state) -> None:
        pass  # dropped: configuration, caches, anything that is not the data ingest reads

    def __setitem__(self, key, value) -> None:
        pass  # SETITEMS on a mapping subclass's instance

    def append(self, value) -> None:
        pass  # APPENDS on a sequence subclass's instance

    def extend(self, values) -> None:
        pass

    def __repr__(self) -> str:
        return f"<placeholder for a {self.pickled_as} object>"


def placeholder_name(value) -> str | None:
    """``module.name`` when ``value`` is a placeholder (instance or class), else None."""
    if isinstance(value, Placeholder) or (isinstance(value, type) and issubclass(value, Placeholder)):
        return value.pickled_as
    return None


class RestrictedUnpickler(pickle.Unpickler):
    """``pickle.Unpickler`` whose ``find_class`` imports only :data:`_ALLOWED`; every other
    global becomes a :class:`Placeholder` subclass named after it."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._placeholders: dict[tuple[str, str], type] = {}

    def find_class(self, module: str, name: str):
        if (module, name) in _ALLOWED:
            return super().find_class(module, name)
        key = (module, name)
        if key not in self._placeholders:
            self._placeholders[key] = _PlaceholderMeta(
                str(name)[:64] or "unnamed", (Placeholder,), {"pickled_as": f"{module}.{name}"}
            )
        return self._placeholders[key]


def safe_loads(data: bytes, path: str | None = None):
    """Unpickle ``data`` with :class:`RestrictedUnpickler` (latin-1 for Python 2 strings).

    The result may hold :class:`Placeholder` objects where the pickle had objects of other
    classes; a top-level placeholder is refused here (there is no data in it)."""
    try:
        obj = RestrictedUnpickler(io.BytesIO(data), encoding="latin1").load()
        if placeholder_name(obj) is not None:
            raise UnsafePickle(
                f"pickle holds a {placeholder_name(obj)} object, not a numpy array or plain container; "
                "refused without running it"
            )
        return obj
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
