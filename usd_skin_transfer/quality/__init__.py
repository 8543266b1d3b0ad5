"""The quality lab: what judges a transfer, never what makes one. No ``pxr``.

In dependency order: ``reference_matching`` and ``reference`` (the paper's
plain method as its authors' sample does it), ``baselines`` (closest point and
the plain method), ``skeleton_roles``, ``body_axes`` and ``poses`` (test poses
from joint names), ``metrics`` (stretch, follow, weight error), ``evaluation``
(a garment's figures against the baselines and the truth), ``pictures`` and
``report`` (the run's findings as data).
"""
