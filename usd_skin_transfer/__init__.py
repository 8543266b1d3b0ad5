"""usd_skin_transfer: robust skin-weight transfer from UsdSkel bodies to garments.

Two front doors:

* :func:`transfer_stage` binds every garment of a USD stage to its body's skeleton;
* :func:`transfer_weights` does the same on numpy arrays.

The subpackages are loaded on first use, so ``usd_skin_transfer.core`` runs
without USD. Importing the package still makes the ``SkinTransferAPI`` schema
known to USD however USD is started afterwards (see :mod:`.usd`), so import it
before opening any stage.
"""

from .errors import SkinTransferError
from .lazy import lazy_attributes
from .settings import DEFAULT_SETTINGS, TOLERANCES, TransferSettings
from .usd import announce_schema

__version__ = "0.1.0"

#: Public names loaded on first access, and the module that is their home.
_LAZY = {
    "transfer_weights": "usd_skin_transfer.core.transfer",
    "TransferResult": "usd_skin_transfer.core.results",
    "transfer_stage": "usd_skin_transfer.usd.pipeline",
}

__all__ = [
    "SkinTransferError",
    "TransferSettings",
    "DEFAULT_SETTINGS",
    "TOLERANCES",
    "transfer_weights",
    "TransferResult",
    "transfer_stage",
    "__version__",
]

announce_schema()

__getattr__, __dir__ = lazy_attributes(globals(), _LAZY)
