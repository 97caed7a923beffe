"""Hand families behind one seam.

``registry`` holds the registered :class:`~handopt.families.base.Family` objects (the
built-in ``serial`` and ``fractal``, and any a ``HANDOPT_PLUGINS`` module registers);
``base`` defines the interface, the ``Design`` record, design ids and the result row;
``sampling`` the parameter-space sampling the families share. Each family is a package:
its design and kinematics, evaluation, metrics, inspection and cost model, with its
numba code in ``kernels/`` behind small public wrappers.
"""
