"""File and input helpers: atomic writes (a result, figure or model is whole on disk or not there at all),
safe YAML reading, and the one "unknown name, did you mean" error every reader uses (with its keyword-argument
form, :class:`UnexpectedKeywordError`)."""

from __future__ import annotations

import contextlib
import os
import uuid
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_path", "atomic_write_text", "atomic_write_bytes", "read_yaml", "unknown_name_error",
           "UnexpectedKeywordError", "unexpected_keyword_error"]


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed over ``path`` (``os.replace``).

    The temporary file keeps the target's suffix (so writers that infer a format from it still work) and lives
    in the same directory (so the rename is atomic on POSIX). On an exception it is removed and ``path`` is
    left as it was.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    # Created with mode 0o666 so the umask sets the permissions, as for a file written directly (mkstemp's
    # 0o600 would leave every result, figure and model readable by its owner only).
    tmp = target.with_name(f".{target.stem}.{uuid.uuid4().hex[:12]}{target.suffix}.tmp{target.suffix}")
    os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666))
    try:
        yield tmp
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (fsync'd before the rename)."""
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    atomic_write_bytes(path, text.encode("utf-8"))


def read_yaml(path: str | os.PathLike, what: str, error: type[Exception] = ValueError):
    """Read a YAML file with ``yaml.safe_load`` only; unreadable or malformed files raise ``error`` naming
    ``what`` (e.g. "scenario file") and the path."""
    import yaml

    path = os.fspath(path)
    try:
        with open(path, encoding="utf-8") as fh:
            return yaml.safe_load(fh)
    except OSError as exc:
        raise error(f"cannot read {what} {path!r}: {exc.strerror}") from exc
    except yaml.YAMLError as exc:
        raise error(f"{what} {path!r} is not valid YAML: {exc}") from exc
    except UnicodeDecodeError as exc:
        raise error(f"{what} {path!r} is not UTF-8 text: {exc.reason} at byte {exc.start}") from exc


def unknown_name_error(name, valid, what: str, cutoff: float = 0.6) -> ValueError:
    """``ValueError`` for an unknown ``name`` of kind ``what`` (e.g. "vehicle parameter"), suggesting the closest
    of ``valid`` and listing them all."""
    import difflib

    valid = [str(v) for v in valid]
    close = difflib.get_close_matches(str(name), valid, n=1, cutoff=cutoff)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    return ValueError(f"unknown {what} {name!r}{hint} (valid: {', '.join(valid)})")


class UnexpectedKeywordError(TypeError, ValueError):
    """An unknown keyword argument of a constructor: a ``TypeError``, as Python raises for one, and a ``ValueError``,
    as every other bad input here.

    Libraries that probe a constructor catch the ``TypeError`` and read Python's wording "got an unexpected keyword
    argument 'x'" (torchrl's ``GymEnv`` drops its ``frameskip`` that way); code written against this package's
    "bad input is a ValueError" rule keeps working.
    """


def unexpected_keyword_error(caller: str, name, valid, what: str) -> UnexpectedKeywordError:
    """:class:`UnexpectedKeywordError` for the keyword ``name`` passed to ``caller`` (e.g.
    ``"AUVCurrentEnv.__init__()"``): Python's wording first, then :func:`unknown_name_error`'s "did you mean" and
    the list of ``valid`` names."""
    return UnexpectedKeywordError(f"{caller} got an unexpected keyword argument {str(name)!r}: "
                                  f"{unknown_name_error(name, valid, what)}")
