"""usd_skin_transfer: robust skin-weight transfer from UsdSkel bodies to garments.

Two front doors:

* :func:`transfer_stage` binds every garment of a USD stage to its body's skeleton;
* :func:`transfer_weights` does the same on numpy arrays.

Importing the package registers the ``SkinTransferAPI`` schema with USD, so
import it before opening any stage.
"""

__version__ = "0.1.0"

# Import order is dependency order; schema first so USD's registry sees our plugin.
from .errors import SkinTransferError  # noqa: E402
from .settings import TransferSettings, DEFAULT_SETTINGS, TOLERANCES  # noqa: E402
from . import schema  # noqa: E402,F401
from .transfer import transfer_weights, TransferResult  # noqa: E402
from .pipeline import transfer_stage  # noqa: E402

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
