"""The Fractal Hand family: two tree-shaped passive fingers on one closing actuator.

==============  =========================================================================
``family``      ``FractalFamily`` (the registry's view), ``FractalSettings``,
                ``spec_from_params``
``design``      ``FractalSpec``, kinematics, J_F, G and J_H
``grasp``       ``solve_grasp``: close, lock, release, settle
``evaluate``    ``evaluate_fractal``, ``inspect_fractal``, the test poses
``stiffness``   the object stiffness K_q and its parts K¹, K²
``contacts``    ``object_contacts``: disc contacts with an object (corners too)
``distance``    ``object_sdf2``: signed distance with gradient and Hessian
``potential``   the potential's packed hand and shape arrays
``solver``      the trust-region Newton (Python reference) and its compiled driver
``kernels``     the numba code
==============  =========================================================================
"""
