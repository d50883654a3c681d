"""Files replaced whole or not at all: each is written to a temporary name
beside it, then renamed onto it (``os.replace``, atomic on POSIX), so a
reader, or a run that stops half-way, never sees a partial file."""

import os
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def replacing(path, what=None):
    """Yield the temporary path to write ``path``'s new content to; on a
    clean exit rename it onto ``path``. On any error the temporary file is
    removed and ``path`` left as it was; an ``OSError`` is raised again
    naming ``path`` (not the temporary name), its message prefixed by
    ``what`` ("cannot write snapshot") where given."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        yield tmp
        os.replace(tmp, path)
    except OSError as err:  # full disk, unwritable folder
        tmp.unlink(missing_ok=True)
        reason = err.strerror or str(err)
        raise OSError(err.errno, f"{what} ({reason})" if what else reason, str(path)) from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
