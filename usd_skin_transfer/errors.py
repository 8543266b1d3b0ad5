"""Exceptions raised by usd_skin_transfer.

Every error the tool raises on purpose derives from :class:`SkinTransferError`,
so a pipeline can catch one class. Messages name the offending prim as
``<path>`` so they can be grepped out of build logs.
"""


class SkinTransferError(Exception):
    """Base class of every error raised on purpose by usd_skin_transfer."""


class InputError(SkinTransferError):
    """A stage, layer or array cannot be used as input (missing, not USD, malformed)."""


class MeshError(InputError):
    """Mesh data is broken: NaN points, indices out of range, counts that don't add up."""


class BindingError(InputError):
    """A body's skinning data is inconsistent (joint indices, weight sizes, skeleton)."""


class DiscoveryError(SkinTransferError):
    """No usable body, or a garment named by the user cannot be bound."""


class SettingsError(SkinTransferError, ValueError):
    """A tunable is out of range (from the API, a CLI flag or the schema)."""


class SchemaError(SkinTransferError):
    """A SkinTransferAPI value is out of range or of the wrong kind."""


class AuthoringError(SkinTransferError):
    """The binding could not be authored or did not survive composition."""


class SaveError(SkinTransferError):
    """A layer or the output file cannot be written; nothing was changed."""


class BatchError(SkinTransferError):
    """The batch's cluster cannot be started or reached, or its workers cannot run stages."""


def prim_message(path, what):
    """Format ``what`` about the prim at ``path`` the way every message does.

    Parameters
    ----------
    path : str or Sdf.Path
        Prim path; rendered as ``<path>``.
    what : str
        What is wrong, as a sentence fragment.

    Returns
    -------
    message : str
    """
    return f"<{path}>: {what}"
