"""What the tests check the fast code against: ``reference.reference_evaluate`` (plain
loops over shapely geometry; needs ``handopt[test]``) and ``slow_scores.slow_scores``
(the §6 metrics pose by pose with qhull)."""
