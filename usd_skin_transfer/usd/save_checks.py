"""What must hold before anything is written: the output's path, each layer's file.

Every check runs before the first export, so a run that would fail on its last
file writes none. A file behind a symbolic link is checked (and later replaced)
where it really is.
"""

import os

from pxr import Ar

from ..errors import SaveError

#: Extensions an output layer may have.
OUTPUT_EXTENSIONS = (".usda", ".usdc", ".usd")


def _dir_problem(directory):
    """Why files cannot be created in ``directory``, or None."""
    if not os.path.isdir(directory):
        return "directory does not exist"
    if os.statvfs(directory).f_flag & os.ST_RDONLY:
        return "read-only filesystem"
    # Root passes os.access whatever the mode, so read the bits too.
    if not os.access(directory, os.W_OK) or not os.stat(directory).st_mode & 0o222:
        return "directory is not writable"
    return None


def file_behind(path):
    """The file a save of ``path`` must replace: a symbolic link's target, not the link.

    Replacing the link itself would cut it (a ``latest`` link to a versioned layer)
    and leave its target as it was.

    Parameters
    ----------
    path : str

    Returns
    -------
    str
        Absolute path.
    """
    return os.path.realpath(path)


def _read_only(path):
    # The bits, not os.access: root passes os.access whatever the mode.
    return os.path.exists(path) and not os.stat(path).st_mode & 0o222


def _file_problem(path):
    """Why an existing file ``path`` must not be replaced, or None."""
    path = file_behind(path)
    problem = _dir_problem(os.path.dirname(path))
    if problem is None and _read_only(path):
        problem = "read-only file"
    return problem


def check_output(stage_path, output):
    """Raise ``SaveError`` unless ``output`` can be written as an overlay of ``stage_path``.

    Parameters
    ----------
    stage_path, output : str

    Raises
    ------
    SaveError
        Wrong extension, ``output`` is the input stage, or it cannot be written.
    """
    if os.path.splitext(output)[1].lower() not in OUTPUT_EXTENSIONS:
        raise SaveError(f"{output}: output must be .usda, .usdc or .usd")
    if os.path.exists(output) and os.path.samefile(stage_path, output):
        raise SaveError(f"{output}: is the input stage; choose another output")
    problem = _file_problem(output)
    if problem:
        raise SaveError(f"{output}: cannot write ({problem})")


def check_report_path(path, *, directory=False):
    """Raise ``SaveError`` unless a report can be written at ``path`` (its folders made).

    Checked before the run, since the report is written after the layers are saved.

    Parameters
    ----------
    path : str
        The JSON file (``--report``), or with ``directory`` the folder (``--report-dir``).
    directory : bool
    """
    report = file_behind(os.path.join(path, "report.json") if directory else path)
    existing = os.path.dirname(report)
    while not os.path.isdir(existing) and not os.path.lexists(existing):
        existing = os.path.dirname(existing)
    problem = _dir_problem(existing) if os.path.isdir(existing) else "not a directory"
    if problem is None and os.path.isdir(report):
        problem = "is a directory"
    if problem is None and _read_only(report):
        problem = "read-only file"
    if problem:
        raise SaveError(f"{path}: cannot write the report ({problem})")


def check_output_apart(output, layers):
    """Raise ``SaveError`` when ``output`` is the file of one of ``layers``.

    ``-o`` must leave every input as it was; an output naming a sublayer or an
    asset the stage reads would overwrite it with the overlay.

    Parameters
    ----------
    output : str
    layers : iterable of Sdf.Layer
        The layers the stage composes.
    """
    if not os.path.exists(output):
        return
    for layer in layers:
        path = layer.realPath
        if path and os.path.exists(path) and os.path.samefile(path, output):
            raise SaveError(f"{output}: the stage reads this layer, so the overlay would "
                            "overwrite it; choose another output")


def layer_problem(layer):
    """Why ``layer`` cannot be saved in place, or None.

    Parameters
    ----------
    layer : Sdf.Layer

    Returns
    -------
    str or None
    """
    if layer.anonymous or not layer.realPath:
        return "in-memory layer"
    if Ar.IsPackageRelativePath(layer.identifier) or layer.realPath.lower().endswith(".usdz"):
        return "inside a .usdz package"
    if not layer.permissionToSave:
        return "permission to save is off"
    return _file_problem(layer.realPath)
