"""The course workspace as a file on disk: found, checked and read with scipy, or a one-line error.

:func:`read_workspace_file` reads a MATLAB 5 workspace (``ws_homework_3_2024.mat``) with
:func:`scipy.io.loadmat` only: no pickle, nothing in the file is executed. Before scipy sees the
file, the path is checked (it names a readable regular file of a plausible size) and the MATLAB 5
header and every top-level element's tag are scanned: an element claiming more bytes than follow
it, or data that decompress past ``max_bytes``, is reported with its byte position instead of
becoming a "missing variable" or a huge allocation inside scipy. Every failure is one of four
exceptions (:class:`WorkspaceNotFoundError`, :class:`WorkspacePermissionError`,
:class:`WorkspaceIsADirectoryError`, :class:`WorkspaceError`), subclasses of the built-in ones,
whose message names the file and the cause and which Jupyter shows as that one line. What the
variables must hold is :mod:`~multirotor_lib.experiments.flightlog`'s concern.

>>> read_workspace_file("/nonexistent/ws_homework_3_2O25.mat")
Traceback (most recent call last):
    ...
multirotor_lib.experiments.workspace_file.WorkspaceNotFoundError: course workspace '/nonexistent/ws_homework_3_2O25.mat' does not exist (nor does its folder '/nonexistent')
"""
import numbers
from pathlib import Path

import numpy as np


class _OneLine:
    """Mixin: IPython and Jupyter show the error as its one-line message, without the traceback.

    A wrong path or a corrupt file is the reader's mistake, not the library's: the message
    says what is wrong with which file; the stack of frames says nothing more.
    """

    def _render_traceback_(self):
        return [f"{type(self).__name__}: {self}"]


class WorkspaceError(_OneLine, ValueError):
    """A course workspace that exists but cannot be used (corrupt, too large, wrong layout)."""


class WorkspaceNotFoundError(_OneLine, FileNotFoundError):
    """The workspace path names nothing (or a dangling symbolic link)."""


class WorkspacePermissionError(_OneLine, PermissionError):
    """The workspace cannot be read: the operating system's reason is in the message."""


class WorkspaceIsADirectoryError(_OneLine, IsADirectoryError):
    """The workspace path names a folder, not a file."""


#: The largest workspace :func:`read_workspace_file` reads by default [bytes], on disk and once decompressed
#: (the course files: 3 MB on disk, 4.3 MB of data). Pass ``max_bytes`` for a longer flight.
MAX_WORKSPACE_BYTES = 64 * 2**20
_MAT_HEADER_BYTES = 128
_MI_MATRIX, _MI_COMPRESSED = 14, 15


def read_workspace_file(path, *, max_bytes=MAX_WORKSPACE_BYTES):
    """The variables of the MATLAB 5 workspace at ``path`` (a dict, as ``scipy.io.loadmat(path,
    squeeze_me=True, struct_as_record=False)`` gives them), after checking the file and scanning its
    elements; ``max_bytes`` bounds its size on disk and its data once decompressed. Raises the four
    errors of this module (see its docstring).
    """
    import os

    import scipy.io

    if isinstance(max_bytes, (bool, np.bool_)) or not isinstance(max_bytes, numbers.Integral) or max_bytes < 1:
        raise ValueError(f"max_bytes must be a positive whole number of bytes, got {max_bytes!r}")
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a file path (str or pathlib.Path), got {type(path).__name__}")
    path = Path(path)
    size = _check_file(path, max_bytes)
    _scan_mat5(path, size, max_bytes)
    try:
        workspace = scipy.io.loadmat(path, squeeze_me=True, struct_as_record=False)
    except NotImplementedError:
        raise WorkspaceError(f"{path.name}: MATLAB v7.3 (HDF5) files are not supported; "
                             "save the workspace with save(..., '-v7')") from None
    except PermissionError as err:
        raise WorkspacePermissionError(f"course workspace {str(path)!r} cannot be read: {_os_reason(err)}") from None
    except MemoryError:
        raise WorkspaceError(f"{path.name} needs more memory than is available to be read") from None
    except Exception as err:   # scipy's MatReadError, struct.error, IndexError, zlib.error, ...
        reason = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise WorkspaceError(f"{path.name} is not a readable MATLAB workspace: {reason}") from None
    return workspace


def _megabytes(n):
    return f"{n / 2**20:.3g} MiB" if n >= 2**20 else f"{n} bytes"


def _os_reason(err):
    return err.strerror or type(err).__name__


def _not_found_message(path):
    from difflib import get_close_matches
    message = f"course workspace {str(path)!r} does not exist"
    parent = path.parent
    try:
        names = sorted(entry.name for entry in parent.iterdir() if entry.name.lower().endswith(".mat"))
    except OSError:
        names = []
    close = get_close_matches(path.name, names, n=1, cutoff=0.8)
    if close:
        message += f" (did you mean {str(parent / close[0])!r}?)"
    elif not parent.is_dir():
        message += f" (nor does its folder {str(parent)!r})"
    return message


def _check_file(path, max_bytes):
    """The workspace's size after checking it names a readable regular file; raises the contract's errors."""
    import errno as errnos
    import os
    import stat

    try:
        link = os.lstat(path)
    except FileNotFoundError:
        raise WorkspaceNotFoundError(_not_found_message(path)) from None
    except NotADirectoryError:
        raise WorkspaceNotFoundError(f"course workspace {str(path)!r} does not exist: "
                                     "a part of its path is a file, not a folder") from None
    except PermissionError as err:
        raise WorkspacePermissionError(f"course workspace {str(path)!r} cannot be reached: {_os_reason(err)} "
                                       "(a folder on its path is not searchable)") from None
    except (OSError, ValueError) as err:
        raise WorkspaceError(f"course workspace {str(path)!r} cannot be looked up: "
                             f"{_os_reason(err) if isinstance(err, OSError) else err}") from None
    info = link
    if stat.S_ISLNK(link.st_mode):
        try:
            target = os.readlink(path)
        except OSError:
            target = "?"
        try:
            info = os.stat(path)
        except FileNotFoundError:
            raise WorkspaceNotFoundError(f"course workspace {str(path)!r} is a symbolic link to {target!r}, "
                                         "which does not exist (a dangling link)") from None
        except PermissionError as err:
            raise WorkspacePermissionError(f"course workspace {str(path)!r} is a symbolic link to {target!r}, "
                                           f"which cannot be reached: {_os_reason(err)}") from None
        except OSError as err:
            reason = "a loop of symbolic links" if err.errno == errnos.ELOOP else _os_reason(err)
            raise WorkspaceError(f"course workspace {str(path)!r} is a symbolic link to {target!r}, "
                                 f"which cannot be followed: {reason}") from None
    if stat.S_ISDIR(info.st_mode):
        raise WorkspaceIsADirectoryError(f"course workspace {str(path)!r} is a folder, not a .mat file")
    if not stat.S_ISREG(info.st_mode):
        kind = ("a named pipe" if stat.S_ISFIFO(info.st_mode) else "a socket" if stat.S_ISSOCK(info.st_mode)
                else "a device" if stat.S_ISCHR(info.st_mode) or stat.S_ISBLK(info.st_mode) else "not a file")
        raise WorkspaceError(f"course workspace {str(path)!r} is {kind}, not a regular .mat file")
    size = int(info.st_size)
    if size == 0:
        raise WorkspaceError(f"course workspace {str(path)!r} is empty (0 bytes): not a MATLAB workspace")
    if size < _MAT_HEADER_BYTES:
        raise WorkspaceError(f"course workspace {str(path)!r} has only {size} bytes, fewer than the "
                             f"{_MAT_HEADER_BYTES}-byte header of a MATLAB 5 file: it is truncated or not a workspace")
    if size > max_bytes:
        raise WorkspaceError(f"course workspace {str(path)!r} is {_megabytes(size)}, above the limit of "
                             f"{_megabytes(max_bytes)} (the course file is 3 MB); pass max_bytes= to read it anyway")
    return size


def _scan_mat5(path, size, max_bytes):
    """Check the MATLAB 5 header and every top-level element's size before scipy reads the file.

    Each element's tag states its byte count: it must fit in the file, and the data once
    decompressed (streamed, never held) must stay within ``max_bytes``. A forged or
    truncated tag is reported here instead of becoming a "missing variable" or a huge
    allocation inside scipy.
    """
    import struct

    name = str(path)
    try:
        handle = open(path, "rb")
    except PermissionError as err:
        raise WorkspacePermissionError(f"course workspace {name!r} cannot be read: {_os_reason(err)}") from None
    except IsADirectoryError:
        raise WorkspaceIsADirectoryError(f"course workspace {name!r} is a folder, not a .mat file") from None
    except FileNotFoundError:
        raise WorkspaceNotFoundError(_not_found_message(path)) from None
    except OSError as err:
        raise WorkspaceError(f"course workspace {name!r} cannot be opened: {_os_reason(err)}") from None
    with handle:
        header = handle.read(_MAT_HEADER_BYTES)
        if len(header) < _MAT_HEADER_BYTES:
            raise WorkspaceError(f"course workspace {name!r} has only {len(header)} bytes, fewer than the "
                                 f"{_MAT_HEADER_BYTES}-byte header of a MATLAB 5 file")
        endian = {b"IM": "<", b"MI": ">"}.get(header[126:128])
        if header[:10] == b"MATLAB 7.3" or (endian and struct.unpack(endian + "H", header[124:126])[0] == 0x0200):
            raise WorkspaceError(f"{path.name}: MATLAB v7.3 (HDF5) files are not supported; "
                                 "save the workspace with save(..., '-v7')")
        if endian is None or not header.startswith(b"MATLAB"):
            raise WorkspaceError(f"{path.name} is not a readable MATLAB workspace: no MATLAB 5 header "
                                 "(the file should start with 'MATLAB 5.0 MAT-file')")
        position, data_bytes = _MAT_HEADER_BYTES, 0
        while size - position >= 8:
            handle.seek(position)
            kind, nbytes = struct.unpack(endian + "II", handle.read(8))
            if kind >> 16:   # a "small data element": type and size share the first word, 4 bytes of data
                position += 8
                continue
            if nbytes > size - position - 8:
                raise WorkspaceError(
                    f"{path.name} is corrupt or truncated: the element at byte {position} claims "
                    f"{_megabytes(nbytes)} but only {_megabytes(size - position - 8)} follow it")
            if kind == _MI_COMPRESSED:
                data_bytes = _inflated_size(handle, nbytes, path, position, data_bytes, max_bytes, endian)
            else:
                data_bytes += nbytes
            if data_bytes > max_bytes:
                raise WorkspaceError(f"{path.name} holds {_megabytes(data_bytes)} of data or more once "
                                     f"decompressed, above the limit of {_megabytes(max_bytes)} (the course "
                                     "file holds 4.3 MB); pass max_bytes= to read it anyway")
            position += 8 + nbytes
            if kind == _MI_MATRIX:
                position += -nbytes % 8
    return data_bytes


def _inflated_size(handle, nbytes, path, position, data_bytes, max_bytes, endian):
    """Decompress one miCOMPRESSED element chunk by chunk, counting bytes; stops past ``max_bytes``."""
    import struct
    import zlib

    inflater, remaining, inflated, inner = zlib.decompressobj(), nbytes, 0, b""
    chunk = 1 << 20
    try:
        while remaining > 0 or inflater.unconsumed_tail:
            data = inflater.unconsumed_tail
            if not data:
                data = handle.read(min(chunk, remaining))
                remaining -= len(data)
                if not data:
                    break
            out = inflater.decompress(data, chunk)
            if len(inner) < 8:
                inner += out[:8 - len(inner)]
            inflated += len(out)
            if data_bytes + inflated > max_bytes:
                return data_bytes + inflated
            if inflater.eof:
                break
    except zlib.error as err:
        raise WorkspaceError(f"{path.name} is corrupt: the compressed element at byte {position} "
                             f"does not decompress ({err})") from None
    if len(inner) == 8:
        declared = struct.unpack(endian + "II", inner)[1]
        if declared > inflated - 8:
            raise WorkspaceError(f"{path.name} is corrupt or truncated: the compressed element at byte "
                                 f"{position} claims {_megabytes(declared)} but holds {_megabytes(inflated - 8)}")
    return data_bytes + inflated

