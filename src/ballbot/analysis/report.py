"""One call that analyses a robot's model at upright: what ``ballbot analyze`` prints.

Eigenvalues, controllability and observability (rank with tolerance, PBH modes), the
decomposition into decoupled subsystems (after the input change that decouples them) and
Lotfiani's normal-form condition.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ballbot.params import RobotParams


def analyze_robot(robot: RobotParams, model: str = "3d", *, normal_form: bool = True,
                  measured: tuple[str, ...] | None = None) -> dict[str, Any]:
    """Analyse the linearization of a robot's model at upright.

    Parameters
    ----------
    robot : RobotParams
    model : {"3d", "planar"}
        The plant.
    normal_form : bool
        Also check Lotfiani's normal-form condition (eq. 14-15; about 2 s for the 3D model).
    measured : tuple of str, optional
        States measured for the observability test (default: all, C = I).

    Returns
    -------
    dict
        ``eigenvalues``, ``unstable_eigenvalues``, ``controllability`` and ``observability``
        (rank reports), ``subsystems`` (decomposition after decoupling the inputs),
        ``normal_form`` and a human-readable ``summary`` list of lines.
    """
    from ballbot.analysis.controllability import controllability_report, observability_report
    from ballbot.analysis.linearize import linearize
    from ballbot.analysis.structure import decouple_inputs
    from ballbot.models.factory import make_plant

    lin = linearize(make_plant(robot, model))
    names = list(lin.state_names)
    eig = np.linalg.eigvals(lin.A)
    ctrb = controllability_report(lin.A, lin.B, names=names)
    c = (np.eye(len(names)) if not measured
         else np.eye(len(names))[[names.index(m) for m in measured]])
    obs = observability_report(lin.A, c, names=names)
    dec = decouple_inputs(lin.A, lin.B, names=names, input_names=list(lin.input_names))
    out: dict[str, Any] = {
        "robot": robot.name, "model": model,
        "equilibrium": {"x0": lin.x0, "u0": lin.u0, "state": names},
        "eigenvalues": eig,
        "unstable_eigenvalues": eig[eig.real > 1e-9],
        "controllability": ctrb.to_dict(),
        "observability": obs.to_dict(),
        "subsystems": {
            "input_transformation_T": dec.T,
            "virtual_inputs": list(dec.virtual_names),
            "virtual_input_combinations": list(dec.combinations),
            "decomposition": dec.decomposition.to_dict(),
        },
    }
    lines = [str(ctrb), str(obs), "subsystems after the input change u = T v:",
             str(dec.decomposition)]
    if normal_form:
        from ballbot.analysis.normal_form import check_normal_form

        system = "3d" if model == "3d" else "two-planes"
        try:
            nf = check_normal_form(system, robot, evaluation="numeric")
            out["normal_form"] = {"system": system, "holds": nf.holds, "residual": nf.residual,
                                  "max_relative_residual": nf.max_relative_residual,
                                  "meaning": nf.meaning}
            lines.append(f"normal form (Lotfiani eq. 14-15, {system}): "
                         f"{'holds' if nf.holds else 'does not hold'}. {nf.meaning}")
        except ValueError as exc:
            out["normal_form"] = {"system": system, "holds": None, "meaning": str(exc)}
            lines.append(f"normal form: not checked ({exc})")
    out["summary"] = lines
    return out
