"""SPEC §1–§3 and §6 typed in once for the Python suite: the paper's values, independent of the code.

Every test that needs a parameter's specified default takes it from here, so the spec is
transcribed in one place (the Rust tests have theirs in the library's `Default` impls, which
`test_validate.py` checks these against through the packaged modelDescription.xml).
"""

import math

# Every parameter with its specified default and unit; `None` unit: not checked.
PARAMETERS = {
    "HddPlant": {
        "m": (1.0, "kg"),
        "sigma0": (1e5, "N/m"),
        "sigma1": (math.sqrt(1e5), "N.s/m"),
        "sigma2": (0.4, "N.s/m"),
        "fc": (1.0, "N"),
        "fs": (1.5, "N"),
        "vs": (0.001, "m/s"),
        "kappa": (0.0, None),
        "d_amp": (0.1, "N"),
        "d_omega": (20.0, "rad/s"),
        "x0": (0.0, "m"),
        "v0": (0.0, "m/s"),
        "z0": (0.0, "m"),
    },
    "HddAdaptiveController": {
        "lambda": (1.0, "1/s"),
        "k": (10.0, None),
        "k_sigma": (1.0, None),
        "k_m": (1.0, None),
        "k_phi": (1.0, None),
        "sigma_sigma": (0.1, None),
        "sigma_m": (0.1, None),
        "sigma_phi": (0.1, None),
        "gamma": (1.0, None),
        "sigma_w": (1.0, None),
        "rbf_nodes": (5, None),
        "rbf_x_span": (1.5, "m"),
        "rbf_v_span": (7.5, "m/s"),
        "rbf_width": (3.75, None),
        "boundary_layer": (0.0, None),
        "u_max": (0.0, "N"),
        "ref_amplitude": (1.0, "m"),
        "ref_omega": (5.0, "rad/s"),
        "external_reference": (False, None),
    },
    "HddPidController": {
        "kp": (10.0, "N/m"),
        "ki": (10.0, "N/(m.s)"),
        "kd": (10.0, "N.s/m"),
        "u_max": (0.0, "N"),
        "ref_amplitude": (1.0, "m"),
        "ref_omega": (5.0, "rad/s"),
        "external_reference": (False, None),
    },
}


# SPEC §7: the loop FMU has every parameter of the three, which law closes it and the period.
PARAMETERS["HddServoLoop"] = {
    **PARAMETERS["HddPlant"],
    **PARAMETERS["HddAdaptiveController"],
    **PARAMETERS["HddPidController"],
    "controller": (0, None),
    "sample_period": (1e-4, "s"),
}


def defaults(model_id):
    """`{name: default}` of one FMU's parameters."""
    return {name: value for name, (value, _) in PARAMETERS[model_id].items()}
