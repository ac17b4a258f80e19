"""The error a user's input causes, and how an OS error reads on the command line."""

from __future__ import annotations

from pathlib import Path


class UserError(Exception):
    """An error caused by the user's input; printed without a traceback."""


def os_error_text(err: OSError) -> str:
    """"<file>: <reason>" of an OSError (permissions, a full disk, a symlink loop, a file where a folder should
    be), as the command line prints it."""
    if err.filename is None:
        return err.strerror or str(err)
    if isinstance(err, FileExistsError | NotADirectoryError):  # making a folder: the file in the way
        path = Path(err.filename)
        file = next((p for p in (path, *path.parents) if p.is_file()), None)
        if file is not None:
            return f"{file}: a file, where a folder is needed"
    return f"{err.filename}: {err.strerror or err}"
