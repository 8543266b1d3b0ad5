"""Compiled loops and the direct CHOLMOD binding, the core's code below numpy.

``jit`` compiles a loop with numba when it pays (loaded on first need, sizes
in ``jit.THRESHOLDS``); the loops themselves are ``topology_loops``,
``geometry_loops``, ``weight_loops``, ``influence_loops`` and
``closest_loops``, each plain Python over numpy arrays with a numpy or libigl
twin it is tested against. ``cholmod`` calls the CHOLMOD library of the
kvxopt wheel through ctypes.

They share one folder rather than sitting beside the algorithms they serve
because they obey other rules than the rest of the core (numba's nopython
subset, no Python objects, the GIL released), share one compile mechanism,
and several serve more than one algorithm (``weight_loops`` serves matching,
inpainting and smoothing). The algorithm modules then read as the method;
what is compiled, and why, is in one place.
"""
