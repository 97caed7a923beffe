"""Depth against stability for variants of the Fractal Hand: an experiment outside the
model (docs/model.md §7, "Measured: depth against stability").

For the default fractal design at depths 1-4 (or the constants given with ``--set``), it
prints ``stable_fraction/settled_fraction`` per object at the default test poses and,
per variant, on how many of the eight non-circular objects the stable fraction does not
fall from n = 1 to n = 4 (the paper's depth claim asks 7 of 8).

``--lock-root`` holds each finger's level-1 joint (the pivot on the actuator) at 0 in
both grasp stages and in K_q, as if the root link were fixed to the carriage. The model
has no such option: the script replaces the grasp module's stage minimiser and
stiffness call for the run (the Python stages around the compiled Newton, whose steps
are the compiled grasp's), so its numbers are for planning, not results.

    python benchmarks/fractal_variants.py [--lock-root] [--set k_s=0.1 rho=0.01]
"""
from __future__ import annotations

import argparse

OBJECTS = [f"T{i}" for i in range(1, 11)]
NON_CIRCULAR = OBJECTS[2:]


def _lock_root(grasp) -> None:
    minimise, stiffness = grasp._minimise, grasp.object_stiffness

    def locked_minimise(spec, shape, shp, stage, z0, lo, hi, *args, **kw):
        roots = (3, 3 + 2 ** spec.n - 1)  # θ₁ of each finger in u = (q, Θ₁, Θ₂, a)
        lo, hi, z0 = lo.copy(), hi.copy(), z0.copy()
        for i, c in enumerate(stage[1]):
            if c in roots:
                lo[i] = hi[i] = z0[i] = 0.0
        return minimise(spec, shape, shp, stage, z0, lo, hi, *args, **kw)

    def locked_stiffness(H, K1, K2, *, locked, **kw):
        nj = (len(locked) - 1) // 2
        locked = locked.copy()
        locked[0] = locked[nj] = True
        return stiffness(H, K1, K2, locked=locked, **kw)

    grasp._solve_compiled = lambda *a, **k: None
    grasp._minimise = locked_minimise
    grasp.object_stiffness = locked_stiffness


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--lock-root", action="store_true", help="hold each finger's level-1 joint at 0")
    ap.add_argument("--set", nargs="*", default=[], metavar="NAME=VALUE",
                    help="fractal constants in SI, e.g. k_s=0.1 rho=0.01")
    args = ap.parse_args(argv)
    from handopt.families.fractal import grasp
    from handopt.families.fractal.design import FractalSpec
    from handopt.families.fractal.evaluate import evaluate_fractal
    from handopt.objects import builtin

    consts = {k: float(v) for k, v in (a.split("=", 1) for a in args.set)}
    if args.lock_root:
        _lock_root(grasp)
    print(f"{'root locked' if args.lock_root else 'the model'}, {consts or 'defaults'}; stable/settled")
    print("n  " + " ".join(f"{o:>10}" for o in OBJECTS))
    stable = {}
    for n in (1, 2, 3, 4):
        spec = FractalSpec.from_params(n=n, **consts)
        rows = {o: evaluate_fractal(spec, builtin(o)) for o in OBJECTS}
        stable[n] = {o: r["stable_fraction"] for o, r in rows.items()}
        print(f"{n}  " + " ".join(f"{r['stable_fraction']:.3f}/{r['settled_fraction']:.2f}" for r in rows.values()))
    ok = [o for o in NON_CIRCULAR if all(stable[n + 1][o] >= stable[n][o] for n in (1, 2, 3))]
    print(f"non-decreasing from n = 1 to 4 on {len(ok)} of {len(NON_CIRCULAR)} non-circular objects: "
          f"{' '.join(ok) or 'none'}")


if __name__ == "__main__":
    main()
