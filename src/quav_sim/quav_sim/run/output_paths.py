"""Output paths checked before a run starts: one that cannot be written is bad input.

Imports nothing heavy (no kernels), so that bad input is answered at once.
"""

import os

from quav_core.errors import QuavError


class OutputPathError(QuavError):
    """An output path that cannot be written (bad input: nothing is run)."""


def probe_file(flag: str, path: str) -> None:
    """Create (and remove) ``path.partial``, creating missing parent directories; an
    OutputPathError naming ``flag`` when that fails."""
    if os.path.isdir(path):
        raise OutputPathError(f'{flag}: {path} is a directory, expected a file path')
    probe = f'{path}.partial'
    try:
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        with open(probe, 'wb'):
            pass
        os.remove(probe)
    except OSError as exc:
        raise OutputPathError(f'{flag}: cannot write {path}: {exc.strerror or exc}') from None


def _probe_dir(flag: str, path: str, must_be_new: bool) -> None:
    """Check that directory ``path`` can be made (``must_be_new``) or used, and written."""
    try:
        if must_be_new:
            parent = os.path.dirname(os.path.abspath(path))
            os.makedirs(parent, exist_ok=True)
            probe = os.path.join(parent, f'.{os.path.basename(path)}.probe')
            os.mkdir(probe)
            os.rmdir(probe)
        else:
            os.makedirs(path, exist_ok=True)
            probe = os.path.join(path, '.probe')
            with open(probe, 'wb'):
                pass
            os.remove(probe)
    except OSError as exc:
        raise OutputPathError(f'{flag}: cannot write {path}: {exc.strerror or exc}') from None


def check_output_paths(summary: str | None = None, trace: str | None = None,
                       record: str | None = None, run_dir: str | None = None) -> None:
    """Raise OutputPathError (one line naming the flag) for an output path that cannot be
    written, before anything runs."""
    if summary:
        probe_file('--summary', summary)
    if trace:
        probe_file('--trace', trace)
        if summary and os.path.abspath(summary) == os.path.abspath(trace):
            raise OutputPathError(f'--trace: {trace} is also the --summary path')
    if record:
        _probe_dir('--record', record, must_be_new=True)
    if run_dir:
        _probe_dir('--run-dir', run_dir, must_be_new=False)
