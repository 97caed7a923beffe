"""The serial (Model W) family: two mirrored fingers of 1–3 R/P joints on a palm.

==================  ===================================================================
``family``          ``SerialFamily`` (the registry's view), ``SerialSettings``
``design``          ``SerialDesign``, the 14 topologies, kinematics, ``design_from_params``
``grids``           the pose grid, its test-box warnings, the sampled commands (``design_commands``)
``fields``          finger models and hand energy fields, ``settle``
``tables``          finger energy tables shared across palm widths and the mirror finger
``energy_tables``   one finger's energy table over poses
``evaluate``        ``evaluate_serial``, ``evaluate_serial_group``, ``field_for``
``scoring``         ``field_scores``: the six metrics of a field (fast path)
``caging``          ``escape_barrier``, ``cage_depth``
``wrench``          ``wrench_field``
``ball``            ``ball_radius`` (Ferrari–Canny, qhull)
``metrics``         the metric names and their aggregation
``inspection``      ``inspect_serial``, ``parse_command``
``cost``            the sweep's cost model of a serial pair
``resources``       memory per worker
``packing``         ``pack_shape``: a shape as the kernels' arrays
``kernels``         the numba code
==================  ===================================================================
"""
