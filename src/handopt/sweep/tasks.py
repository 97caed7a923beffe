"""Evaluating designs of either family against objects, as sweep rows."""
from __future__ import annotations

import math
import time
import traceback
from dataclasses import dataclass

from handopt.families.serial.evaluate import evaluate_serial
from handopt.families.serial.design import Constants
from handopt.families.serial.metrics import METRICS as SERIAL_METRICS
from handopt.families.serial.grids import Resolution
from handopt.sweep.alloc import tune_allocator
from handopt.sweep.sampling import Design, serial_design_from_params

__all__ = ["ModelSettings", "settings_from_config", "resolve_objects", "evaluate_rows", "evaluate_group_rows",
           "finger_groups",
           "SERIAL_METRICS", "FRACTAL_METRICS", "ALL_METRICS", "MODEL_REVISION", "model_revisions"]

#: Revision of each family's model, kept in a results manifest so that a resume never
#: mixes rows of two models. Raise it when the same config gives different scores.
#: fractal 2: a fingertip in a concave corner touches both walls (objects/contacts.py),
#: and the grasp solver no longer stops where U cannot resolve a step's decrease.
MODEL_REVISION = {"serial": 1, "fractal": 2}

FRACTAL_METRICS = ("stable_fraction", "mean_min_stiffness", "mean_contacts", "mean_displacement",
                   "settled_fraction")
ALL_METRICS = SERIAL_METRICS + FRACTAL_METRICS


@dataclass(frozen=True)
class ModelSettings:
    """Everything a worker needs besides the design and the object (small, picklable)."""

    resolution: Resolution
    constants: Constants
    seed: int
    fractal_offsets: tuple = (-0.01, 0.0, 0.01)
    fractal_angle_step: float = math.radians(15)
    opening_max: float = 0.3
    contact: str = "hertz"


def model_revisions(cfg) -> dict:
    """{family: revision} of the families ``cfg`` sweeps."""
    return {fam: MODEL_REVISION[fam] for fam in MODEL_REVISION if getattr(cfg.families, fam, None) is not None}


def settings_from_config(cfg) -> ModelSettings:
    r = cfg.resolution
    res = Resolution(joint_samples=r.joint_samples, pose_step=r.pose_step, angle_step=r.angle_step,
                     pose_box_x=tuple(r.pose_box.x), pose_box_y=tuple(r.pose_box.y),
                     test_box_x=tuple(r.test_box.x), test_box_y=tuple(r.test_box.y),
                     commands=r.commands, symmetric_fraction=r.symmetric_fraction,
                     boundary_iterations=r.boundary_iterations)
    c = cfg.constants
    const = Constants(r_link=c.r_link, stroke=c.stroke, theta_min=c.theta_min, theta_max=c.theta_max,
                      torque=c.torque, force=c.force, transmission=c.transmission, eps_cage=c.eps_cage)
    fam = cfg.families.fractal
    return ModelSettings(res, const, int(cfg.seed), tuple(r.fractal_offsets), float(r.fractal_angle_step),
                         float(fam.opening_max) if fam else 0.3, fam.contact if fam else "hertz")


def resolve_objects(cfg) -> dict:
    """Object key → Shape for every object of a config."""
    from handopt.objects import builtin, load_object_file

    return {ref.key: (load_object_file(ref.path) if ref.path else builtin(ref.key)) for ref in cfg.objects}


def _fractal_spec(params: dict, st: ModelSettings):
    from handopt.families.fractal.design import FractalSpec

    return FractalSpec.from_params(
        n=int(params["n"]), d_w=params["d_w"], d_p=params["d_p"], level_scale=params["level_scale"],
        r=params["r"], rho=params["rho"], k_s=params["k_s"], k_c=params["k_c"], F_a=params["F_a"],
        theta_lim=params["theta_lim"], opening_max=st.opening_max, contact=st.contact)


def _evaluate_one(design: Design, shape, st: ModelSettings) -> dict:
    if design.family == "serial":
        sd = serial_design_from_params(design.topology, design.params)
        return evaluate_serial(sd, shape, st.resolution, st.constants, st.seed, design.design_id)
    from handopt.families.fractal.evaluate import evaluate_fractal

    out = evaluate_fractal(_fractal_spec(design.params, st), shape, offsets=st.fractal_offsets,
                           angle_step=st.fractal_angle_step)
    out["valid"] = True
    return out


def _reraise_interrupt(exc: BaseException) -> None:
    """Re-raise an interrupt hidden in ``exc``'s chain. A signal handler that raises while
    a numba kernel returns surfaces as ``SystemError(... returned a result with an
    exception set)`` caused by the KeyboardInterrupt: an interrupt, not a failed pair."""
    seen = set()
    e = exc
    while e is not None and id(e) not in seen:
        seen.add(id(e))
        if not isinstance(e, Exception):
            raise e
        e = e.__cause__ or e.__context__


def evaluate_rows(design: Design, objects: list, st: ModelSettings) -> list[dict]:
    """One result row per object; an evaluation that raises gives a row with its error."""
    rows = []
    for key, shape in objects:
        t0 = time.perf_counter()
        row = design.row()
        row["object"] = key
        for m in ALL_METRICS:
            row[m] = math.nan
        try:
            out = _evaluate_one(design, shape, st)
            for m in ALL_METRICS:
                if m in out:
                    row[m] = float(out[m])
            row["valid"] = bool(out.get("valid", True))
            row["error"] = ""
        except Exception as exc:  # recorded, the sweep goes on (exit code 1 at the end)
            _reraise_interrupt(exc)
            row["valid"] = False
            last = traceback.extract_tb(exc.__traceback__)[-1]
            row["error"] = f"{type(exc).__name__}: {exc} ({last.filename.rsplit('/', 1)[-1]}:{last.lineno})"
        row["eval_seconds"] = time.perf_counter() - t0
        rows.append(row)
    return rows


def finger_groups(designs: list[Design]) -> list[list[Design]]:
    """Designs grouped by finger geometry (serial designs differing only in palm width),
    in first-appearance order; fractal designs stay alone. One group is one sweep task,
    so its finger tables are computed once (see :mod:`handopt.families.serial.tables`)."""
    groups: dict = {}
    for d in designs:
        if d.family == "serial":
            key = (d.topology,) + tuple((n, round(v, 12)) for n, v in sorted(d.params.items()) if n != "palm")
        else:
            key = ("fractal", d.design_id)
        groups.setdefault(key, []).append(d)
    return list(groups.values())


def _prepare_group(sds: list, st: ModelSettings, ids: list[str]):
    from handopt.families.serial.evaluate import prepare_serial_group

    return prepare_serial_group(sds, st.resolution, st.constants, st.seed, ids)


def _evaluate_group(sds: list, shape, st: ModelSettings, ids: list[str], prepared=None) -> list[dict]:
    from handopt.families.serial.evaluate import evaluate_serial_group

    return evaluate_serial_group(sds, shape, st.resolution, st.constants, st.seed, ids, prepared)


def evaluate_group_rows(designs: list[Design], objects: list, st: ModelSettings) -> list[dict]:
    """Rows of every (design, object) of a finger group; shared tables for serial groups.

    Falls back to one design at a time if the shared evaluation raises, so that an error
    is recorded against the pair that caused it. Every backend runs its tasks through
    here, so this is where a worker process tunes its allocator (:mod:`.alloc`).
    """
    tune_allocator()
    if len(designs) == 1 or designs[0].family != "serial":
        return [r for d in designs for r in evaluate_rows(d, objects, st)]
    rows = []
    sds = [serial_design_from_params(d.topology, d.params) for d in designs]
    ids = [d.design_id for d in designs]
    # finger models and commands do not depend on the object: once for all of them
    t0 = time.perf_counter()
    try:
        prepared = _prepare_group(sds, st, ids)
    except Exception as exc:
        _reraise_interrupt(exc)
        prepared = None  # each object's evaluation tries again, and records its error
    prep_share = (time.perf_counter() - t0) / (max(len(objects), 1) * len(designs))
    for key, shape in objects:
        try:
            outs = _evaluate_group(sds, shape, st, ids, prepared)
        except Exception as exc:
            _reraise_interrupt(exc)
            for d in designs:
                rows += evaluate_rows(d, [(key, shape)], st)
            continue
        for d, out in zip(designs, outs):
            row = d.row()
            row["object"] = key
            for m in ALL_METRICS:
                row[m] = float(out[m]) if m in out else math.nan
            row.update(valid=bool(out["valid"]), error="", eval_seconds=out["eval_seconds"] + prep_share)
            rows.append(row)
    return rows
