"""Parameter declarations of the machine-file sections other than linkage and hydraulics."""

from __future__ import annotations

from .params import Param

ENGINE_PARAMS = [Param("speed", "rad_per_s", "engine (and pump) speed", positive=True)]

PUMP_PARAMS = [
    Param("displacement", "m3_per_rev", "pump displacement per revolution", positive=True),
    Param("volumetric_efficiency", "1", "delivered / geometric flow", 0.95, 0.5, 1.0),
]

CYLINDER_PARAMS = [
    Param("count", "1", "identical cylinders acting in parallel", 1.0, 1.0, 4.0),
    Param("bore", "m", "piston diameter", positive=True),
    Param("rod", "m", "rod diameter", positive=True),
    Param("coulomb_friction", "N", "seal Coulomb friction per cylinder", 0.0, minimum=0.0),
    Param("viscous_friction", "N_s_per_m", "seal viscous friction per cylinder", 0.0, minimum=0.0),
    Param(
        "friction_smoothing_speed",
        "m_per_s",
        "speed over which friction changes sign",
        0.005,
        positive=True,
    ),
    Param("cushion_length", "m", "cushion length at each end", 0.03, positive=True),
    Param(
        "cushion_damping",
        "N_s_per_m",
        "cushion damping at full depth, per cylinder",
        0.0,
        minimum=0.0,
    ),
    Param(
        "stop_stiffness",
        "N_per_m",
        "end-stop stiffness beyond the stroke, per cylinder",
        1e9,
        positive=True,
    ),
]

REDUCER_PARAMS = [
    Param("ratio", "1", "motor speed / swing speed", positive=True),
    Param("efficiency", "1", "mesh efficiency", 0.92, 0.5, 1.0),
    Param(
        "torsional_stiffness", "N_m_per_rad", "reducer + ring stiffness at the ring", positive=True
    ),
    Param("torsional_damping", "N_m_s_per_rad", "reducer + ring damping at the ring", minimum=0.0),
]

BEARING_PARAMS = [
    Param("coulomb_torque", "N_m", "slewing-bearing friction torque", minimum=0.0),
    Param(
        "viscous_coefficient", "N_m_s_per_rad", "slewing-bearing viscous friction", 0.0, minimum=0.0
    ),
    Param(
        "smoothing_speed",
        "rad_per_s",
        "speed over which friction changes sign",
        0.01,
        positive=True,
    ),
]

SOIL_PARAMS = [
    Param("ground_height", "m", "ground line height in the attachment plane", 0.0),
    Param(
        "cutting_resistance", "N_per_m", "cutting force per metre of tip penetration", minimum=0.0
    ),
    Param("bearing_stiffness", "N_per_m", "vertical soil stiffness under the tip", minimum=0.0),
    Param(
        "smoothing_speed",
        "m_per_s",
        "tip speed over which the cutting force builds",
        0.02,
        positive=True,
    ),
]

INITIAL_POSE_PARAMS = [
    Param("boom_stroke", "m", "boom cylinder stroke at t = 0", minimum=0.0),
    Param("arm_stroke", "m", "arm cylinder stroke at t = 0", minimum=0.0),
    Param("bucket_stroke", "m", "bucket cylinder stroke at t = 0", minimum=0.0),
    Param("swing_angle", "rad", "swing angle at t = 0", 0.0),
    Param(
        "hold_pressure",
        "Pa",
        "pressure of the unloaded side of each cylinder at t = 0",
        0.5e6,
        minimum=0.0,
    ),
]
