"""A restricted unpickler for the pickled parts of stable-baselines3 model files and ``VecNormalize`` statistics.

:func:`check_model_pickles` unpickles them before the real load with an unpickler that imports only the modules
a model needs and calls only what it imported, so a payload is refused (:class:`UnsafePickleError`) before any of
it has run. This narrows what a hostile file can do; it does not make loading untrusted files safe.
"""

from __future__ import annotations

import json
import types
from typing import Any

__all__ = ["UnsafePickleError", "check_model_pickles"]

# What the pickled parts of a stable-baselines3 model and of VecNormalize statistics import: modules by prefix,
# and a few builtins. cloudpickle's dynamic classes (_make_skeleton_class) are not among them: their methods
# would run on loading.
_PICKLE_MODULES = ("numpy", "gymnasium", "gym", "torch", "stable_baselines3", "sb3_contrib", "collections",
                   "copyreg", "_codecs", "functools", "rl_zoo3", "agents.config", "auv_current_env")
_PICKLE_CLOUDPICKLE = {"_make_function", "_builtin_type", "_make_empty_cell", "_make_cell", "_function_setstate",
                       "subimport", "_create_parametrized_type_hint"}
_PICKLE_BUILTINS = {"set", "frozenset", "list", "dict", "tuple", "slice", "range", "complex", "bytearray", "bytes",
                    "int", "float", "str", "bool", "object", "getattr"}


_BUILD_ONLY_TYPES = (types.CodeType, types.FunctionType, types.CellType)


class UnsafePickleError(ValueError):
    """A pickle inside a model file imports or calls something no stable-baselines3 model needs (refused before
    anything in it ran)."""


def _restricted_unpickler():
    import io
    import pickle

    class Restricted(pickle._Unpickler):  # the pure-Python unpickler: its REDUCE can be checked
        def __init__(self, data: bytes, where: str) -> None:
            super().__init__(io.BytesIO(data))
            self.where = where
            self.callables: list[Any] = []

        def find_class(self, module: str, name: str):
            allowed = (module.startswith(tuple(p + "." for p in _PICKLE_MODULES)) or module in _PICKLE_MODULES
                       or (module == "builtins" and name in _PICKLE_BUILTINS and name != "getattr")
                       or (module.startswith("cloudpickle") and name in _PICKLE_CLOUDPICKLE))
            if not allowed:
                raise UnsafePickleError(f"{self.where} holds a pickle that imports {module}.{name}, which no "
                                        "stable-baselines3 model needs: not loaded (nothing in the file has run); "
                                        "it may be an attack, do not load it elsewhere either")
            found = super().find_class(module, name)
            self.callables.append(found)
            return found

        def load_reduce(self):
            func = self.stack[-2]
            # cloudpickle rebuilds a function from the types _builtin_type names: building one runs nothing.
            if not any(func is c for c in self.callables) and func not in _BUILD_ONLY_TYPES:
                raise UnsafePickleError(f"{self.where} holds a pickle that calls {type(func).__name__} "
                                        f"{getattr(func, '__qualname__', '?')!r} built inside the pickle, which no "
                                        "stable-baselines3 model does: not loaded (nothing in the file has run)")
            return super().load_reduce()

        pickle._Unpickler.dispatch  # noqa: B018 - the table the override below joins
        dispatch = dict(pickle._Unpickler.dispatch)
        dispatch[pickle.REDUCE[0]] = load_reduce

    return Restricted


def check_model_pickles(model: bytes, where: str, stats: bytes | None = None,
                        stats_where: str = "statistics file") -> None:
    """Unpickle the pickled parts of a model ``.zip`` (``model``, its bytes: the ``:serialized:`` entries of its
    ``data``) and of its ``vecnormalize.pkl`` (``stats``, its bytes) with a restricted unpickler, which imports only
    numpy, gymnasium, torch, rl-zoo3, stable-baselines3, collections and cloudpickle's function builders and calls
    only what it imported: a payload (``os.system``, ``subprocess``, ``eval``, a class or function built inside the
    pickle and then called) is an :class:`UnsafePickleError` before any of it has run. The ``.pth`` tensors are
    loaded by torch with ``weights_only=True``. An archive whose members unpack to more than
    :data:`auv_current_env.io.MAX_MODEL_BYTES` is a ``ValueError`` (the sizes its headers declare, which
    ``zipfile`` holds every read to). ``where`` and ``stats_where`` name the files in messages (e.g. ``"model file
    '…/best_model.zip'"``). This narrows what a hostile file can do; it does not make loading untrusted files
    safe."""
    import base64
    import io
    import zipfile

    from auv_current_env.io import MAX_MODEL_BYTES

    restricted = _restricted_unpickler()

    def check(blob: bytes, where: str) -> None:
        """Unpickle ``blob`` under the restriction: an unsafe global raises; a damaged pickle is left for the
        real load to report."""
        try:
            restricted(blob, where).load()
        except UnsafePickleError:
            raise
        except Exception:  # noqa: BLE001 - a damaged entry or file: SB3 reports it when loading
            pass

    def scan(value, where: str, depth: int = 0) -> None:
        if isinstance(value, dict) and depth < 8:
            if isinstance(value.get(":serialized:"), str):
                try:
                    blob = base64.b64decode(value[":serialized:"])
                except ValueError:
                    return  # SB3 skips what it cannot decode
                check(blob, where)
            for item in value.values():
                scan(item, where, depth + 1)

    try:
        archive = zipfile.ZipFile(io.BytesIO(model))
    except (zipfile.BadZipFile, OSError, EOFError):
        archive = None  # not a model archive: the load reports it
    data = None
    if archive is not None:
        with archive:
            unpacked = sum(info.file_size for info in archive.infolist())
            if unpacked > MAX_MODEL_BYTES:
                raise ValueError(f"{where} unpacks to {unpacked} bytes; at most {MAX_MODEL_BYTES} are read")
            try:
                data = json.loads(archive.read("data"))
            except (KeyError, ValueError, OSError, zipfile.BadZipFile, EOFError, RuntimeError, NotImplementedError):
                data = None  # no readable "data": the load reports it
    if isinstance(data, dict):
        scan(data, where)
    if stats is not None:
        check(stats, stats_where)
