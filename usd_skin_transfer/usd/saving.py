"""Layer files on disk: open inputs, write layers all or nothing.

:func:`open_layer` opens an input file with USD's failures raised as
``InputError``.  Writes go checks first, then temps, then ``os.replace``:
every layer is exported to a hidden sibling temp file, keeping the file's mode
and, for ``.usd``, its current encoding; only when every export succeeded are
the temps moved over their files. On any failure the temps are removed and the
files are left as they were. While a thread replaces files it is in a save
section (:func:`in_save_section`), which the batch runner's per-stage limits
wait for before they stop that thread, so a stage is never cut off between
two replaces.
"""

import contextlib
import filecmp
import logging
import os
import stat
import tempfile
import threading

from pxr import Sdf, Tf

from ..errors import InputError, SaveError, prim_message
from .save_checks import file_behind, layer_problem

log = logging.getLogger(__name__)

#: Held while a thread enters or leaves a save section, and by whoever checks for one.
SAVE_SECTION_LOCK = threading.Lock()
_saving_threads = set()


@contextlib.contextmanager
def _save_section():
    """Mark the calling thread as replacing files until the block ends."""
    try:
        # Inside the try: an interruption right after the add must still remove it.
        with SAVE_SECTION_LOCK:
            _saving_threads.add(threading.get_ident())
        yield
    finally:
        with SAVE_SECTION_LOCK:
            _saving_threads.discard(threading.get_ident())


def in_save_section(thread_id):
    """Whether the thread ``thread_id`` is replacing files (hold ``SAVE_SECTION_LOCK`` to act on it)."""
    return thread_id in _saving_threads


# --------------------------------------------------------------------------- opening


def open_layer(path):
    """The root layer of the USD file at ``path``, with USD's failures raised as ``InputError``.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    Sdf.Layer

    Raises
    ------
    InputError
        ``"<path>: no such file"``, ``"<path>: not a USD file, or it cannot be
        parsed"`` or ``"<path>: not a readable USD file"``.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise InputError(f"{path}: no such file")
    try:
        layer = Sdf.Layer.FindOrOpen(path)
    except Tf.ErrorException as exc:
        log.debug("cannot open %s: %s", path, exc)
        # from None: the message says what is wrong; USD's own text is in the debug log.
        raise InputError(f"{path}: not a USD file, or it cannot be parsed") from None
    if layer is None:
        raise InputError(f"{path}: not a readable USD file")
    return layer


# --------------------------------------------------------------------------- temps


def _first_line(exc):
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    return lines[-1] if lines else type(exc).__name__


def _export_args(path):
    """Keep a ``.usd`` file in its current encoding (Export would pick crate)."""
    if os.path.splitext(path)[1].lower() != ".usd" or not os.path.exists(path):
        return {}
    return {"format": "usdc" if Sdf.FileFormat.FindById("usdc").CanRead(path) else "usda"}


def _file_mode(path):
    """Mode of the existing file, else what a new file would get under the umask."""
    if os.path.exists(path):
        return stat.S_IMODE(os.stat(path).st_mode)
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def _keep_owner(tmp, path):
    """Give the temp the owner and group of the file it replaces, as far as we may.

    A replace is a new file: without this, a layer in a shared asset folder would
    pass to whoever ran the build, and its group would lose it.
    """
    if not os.path.exists(path):
        return
    info = os.stat(path)
    for uid, gid in ((info.st_uid, info.st_gid), (-1, info.st_gid)):
        try:
            os.chown(tmp, uid, gid)
            return
        except PermissionError:
            continue


def _remove(paths):
    for path in paths:
        if os.path.exists(path):
            os.remove(path)


def _export_temp(layer, path):
    """Export ``layer`` to a hidden sibling of ``path`` (a real file, not a link to one);
    returns the temp path."""
    directory, name = os.path.split(path)
    stem, ext = os.path.splitext(name)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{stem}.", suffix=ext, dir=directory)
        os.close(fd)
    except OSError as exc:
        raise SaveError(f"{path}: cannot write next to it ({exc.strerror})") from None
    try:
        if not layer.Export(tmp, args=_export_args(path)):
            raise SaveError(f"{path}: export failed")
        os.chmod(tmp, _file_mode(path))
        _keep_owner(tmp, path)
    except (OSError, Tf.ErrorException) as exc:
        _remove([tmp])
        raise SaveError(f"{path}: cannot be written ({_first_line(exc)})") from None
    except BaseException:
        _remove([tmp])
        raise
    return tmp


# --------------------------------------------------------------------------- saves


def replace_layers(layers):
    """Export every layer to a temp, then replace all their files (a link's target,
    not the link: :func:`.save_checks.file_behind`); reload them.

    Parameters
    ----------
    layers : sequence of Sdf.Layer
        File-backed layers, already checked (see :func:`.save_checks.layer_problem`).

    Returns
    -------
    list of str
        The files written, sorted.

    Raises
    ------
    SaveError
        An export or a replace failed; no temp file is left behind.
    """
    temps, files = [], [file_behind(layer.realPath) for layer in layers]
    try:
        with _save_section():
            for layer, path in zip(layers, files):
                temps.append(_export_temp(layer, path))
            for tmp, path in zip(temps, files):
                os.replace(tmp, path)
    except OSError as exc:
        raise SaveError(f"{exc.filename}: cannot be replaced ({exc.strerror})") from None
    finally:
        _remove(temps)
    for layer in layers:
        layer.Reload(force=True)
    return sorted(layer.realPath for layer in layers)


def save_layers(layers, owners):
    """Check every layer, then :func:`replace_layers`; nothing is written if one fails.

    Parameters
    ----------
    layers : sequence of Sdf.Layer
    owners : dict
        Layer identifier -> prim path named in the error message.

    Returns and raises as :func:`replace_layers`; a layer that cannot be saved
    in place (see :func:`.save_checks.layer_problem`) raises ``SaveError`` before any export.
    """
    for layer in layers:
        problem = layer_problem(layer)
        if problem:
            raise SaveError(prim_message(owners[layer.identifier], f"cannot save layer "
                                         f"{layer.identifier}: {problem}; nothing was written"))
    _one_layer_per_file(layers, owners)
    return replace_layers(layers)


def _one_layer_per_file(layers, owners):
    """Refuse two edited layers behind one file (a file and a link to it): the second
    replace would undo the first's edits."""
    seen = {}
    for layer in layers:
        first = seen.setdefault(file_behind(layer.realPath), layer)
        if first is not layer:
            raise SaveError(prim_message(owners[layer.identifier], (
                f"{layer.identifier} and {first.identifier} are one file under two names, and "
                f"<{owners[first.identifier]}> edits the other; one save would undo the other: "
                "reference it by one name, or write an overlay with -o; nothing was written")))


def save_overlay(overlay, output):
    """Write the overlay layer to ``output``; an identical existing file is left alone.

    Parameters
    ----------
    overlay : Sdf.Layer
    output : str

    Returns
    -------
    list of str
        ``[abspath(output)]``, or empty when the file already held the same bytes.
    """
    target = file_behind(output)
    with _save_section():
        tmp = _export_temp(overlay, target)
        try:
            if os.path.exists(target) and filecmp.cmp(tmp, target, shallow=False):
                log.debug("%s unchanged", output)
                return []
            os.replace(tmp, target)
        finally:
            _remove([tmp])
    return [os.path.abspath(output)]


def discard_edits(layers):
    """Drop in-memory edits so later opens in this process see the files.

    Parameters
    ----------
    layers : iterable of Sdf.Layer
    """
    for layer in layers:
        try:
            layer.Reload(force=True)
        except Tf.ErrorException:
            log.debug("could not reload %s", layer.identifier)
