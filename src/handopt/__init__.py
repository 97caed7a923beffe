"""handopt: batch design optimizer for planar robot hands.

The public API, by package (``import handopt`` itself stays light: the command line
loads what a command needs):

=================================  =========================================================
``handopt.config``                 ``load_config``, ``load_config_text``; the validated
                                   ``Config`` with the one ``Resolution`` and ``Constants``
``handopt.objects``                ``Shape``, ``builtin`` (T1–T10), ``load_object_file``
``handopt.families.registry``      ``FAMILIES``, ``get``, ``register``: the hand families
``handopt.families.base``          ``Family`` (the interface), ``Design``, ``design_id``,
                                   ``result_row``
``handopt.families.serial``        the Model W family (``evaluate.evaluate_serial``, ...)
``handopt.families.fractal``       the Fractal Hand family (``evaluate.evaluate_fractal``, ...)
``handopt.sweep.runner``           ``run_sweep``: a config into a results dataset
``handopt.sweep.store``            ``read_results``, ``results_schema``
``handopt.rank``                   ``aggregate_designs``, ``rank``, ``pareto_front``
``handopt.inspection``             ``inspect_design``: one design, object, pose in full
``handopt.plot``                   figures (needs ``handopt[plot]``)
``handopt.testing``                the slow reference evaluator the kernels are checked against
=================================  =========================================================
"""

__version__ = "0.4.0"
