"""A published walking parameter set, in this controller's conventions: a documented start for a fit.

MyoSuite's ``MyoLegReflex`` baseline (``myosuite/agents/baseline_Reflex/baseline_params.txt``, the
reflex circuit of Song's Learn-to-Move controller ``loco_reflex_song2019``) ships 46 normalized
values that walked MuJoCo's myolegs v0.5 at about 1.9 m/s.  The controller scales each value into a
gain or an angle (``value * scale + offset``, in degrees for angles) and uses Song & Geyer's angle
conventions: joint angles from the straight leg (pi - flexion), a leg angle ``alpha`` from the
horizontal forward (90 deg standing, smaller with the foot ahead), trunk pitch positive forward.

``myosuite_baseline()`` applies those scales and turns the angles into this controller's
conventions (``params.py``: leg angle from the vertical, foot ahead > 0; knee flexion and ankle
dorsiflexion > 0).  Pathways with no counterpart take this controller's starting values: the tonic
stimulations at Song's 0.01 floor, the frontal-plane placement (MyoSuite's frontal target reads a
hip-adduction angle in its own model frame), the stretch reflexes and the push-off drive at 0.

On myo-sim 0.2.3's myolegs this set does not walk: 1.28 s from the built-in gait's start (measured
2026-12-21; ``docs/reflex-human.md``), so it serves as a fit's start only.

    python -m codesign_reflex.published --out FILE
"""
from __future__ import annotations

import argparse
import math

from . import params as P

#: MyoSuite's baseline_params.txt, in its order (Song's cp_keys; the 46th value is not read by the
#: 45-parameter 3-D circuit)
MYOSUITE_VALUES = (
    1.207831824301272, 0.7035372357928757, 0.6478347740105999, 2.580815062796881, 0.2677354211068296,
    0.7421508441143996, 1.495154675407186, 0.9030467836082665, 3.903736603254893, 3.863302789235134,
    0.8437091161830352, 2.258281266375749, 1.387521240218574, 0.8109769250162832, 1.061151774653069,
    1.983436472346185, 2.639761994531051, 2.264101104476121, 2.124326712114108, 2.502220500652777,
    0.5432375373194053, 3.245001021957889, 3.373167131151853, 0.5352939746335434, 2.489360593238736,
    1.093272317172091, 0.4131732859874349, 1.078029436084591, 0.000758901872571969, 0.007864095170635422,
    0.5532223865212328, 0.5662269304229705, 0.02000169447689727, 3.237641253258740, 0.6151563017975151,
    2.596642410959626, 1.424161567454503, 1.982551978608706, 0.9779024005719503, 0.1706590920394457,
    1.007053243819615, 0.0002636070180139531, 0.5851873357301993, 0.2881897007947996, 2.272987256319532,
    0.6620091597357280,
)
KEYS = ("theta_tgt", "c0", "cv", "alpha_delta", "knee_sw_tgt", "knee_tgt", "knee_off_st", "ankle_tgt",
        "HFL_3_PG", "HFL_3_DG", "HFL_6_PG", "HFL_6_DG", "HFL_10_PG", "GLU_3_PG", "GLU_3_DG", "GLU_6_PG",
        "GLU_6_DG", "GLU_10_PG", "HAM_3_GLU", "HAM_9_PG", "RF_1_FG", "RF_8_DG_knee", "VAS_1_FG", "VAS_2_PG",
        "VAS_10_PG", "BFSH_2_PG", "BFSH_7_DG_alpha", "BFSH_7_PG", "BFSH_8_DG", "BFSH_8_PG", "BFSH_9_G_HAM",
        "BFSH_9_HAM0", "BFSH_10_PG", "GAS_2_FG", "SOL_1_FG", "TA_5_PG", "TA_5_G_SOL", "c0_f", "cv_f",
        "HAB_3_PG", "HAB_3_DG", "HAB_6_PG", "HAD_3_PG", "HAD_3_DG", "HAD_6_PG")
#: Song's scale and offset per key (angles in degrees)
SCALES = {"theta_tgt": (10, 0), "c0": (20, 55), "cv": (2, 0), "alpha_delta": (5, 0), "knee_sw_tgt": (20, 120),
          "knee_tgt": (15, 160), "knee_off_st": (10, 165), "ankle_tgt": (20, 60), "HFL_3_PG": (2, 0),
          "HFL_3_DG": (1, 0), "HFL_6_PG": (1, 0), "HFL_6_DG": (0.5, 0), "HFL_10_PG": (1, 0), "GLU_3_PG": (2, 0),
          "GLU_3_DG": (0.5, 0), "GLU_6_PG": (1, 0), "GLU_6_DG": (0.1, 0), "GLU_10_PG": (0.5, 0),
          "HAM_3_GLU": (1, 0), "HAM_9_PG": (2, 0), "RF_1_FG": (0.3, 0), "RF_8_DG_knee": (0.1, 0),
          "VAS_1_FG": (1, 0), "VAS_2_PG": (2, 0), "VAS_10_PG": (0.3, 0), "BFSH_2_PG": (2, 0),
          "BFSH_7_DG_alpha": (0.5, 0), "BFSH_7_PG": (2, 0), "BFSH_8_DG": (1, 0), "BFSH_8_PG": (1, 0),
          "BFSH_9_G_HAM": (2, 0), "BFSH_9_HAM0": (0.3, 0), "BFSH_10_PG": (2, 0), "GAS_2_FG": (1.2, 0),
          "SOL_1_FG": (1.2, 0), "TA_5_PG": (2, 0), "TA_5_G_SOL": (0.5, 0), "c0_f": (20, 70), "cv_f": (5, 0),
          "HAB_3_PG": (2, 0), "HAB_3_DG": (0.3, 0), "HAB_6_PG": (2, 0), "HAD_3_PG": (2, 0),
          "HAD_3_DG": (0.3, 0), "HAD_6_PG": (2, 0)}
_ANGLES = {"theta_tgt", "c0", "cv", "alpha_delta", "knee_sw_tgt", "knee_tgt", "knee_off_st", "ankle_tgt"}


def song_gains(values=MYOSUITE_VALUES) -> dict[str, float]:
    """Song's scaled parameters (angles in radians) from normalized ``values``."""
    out = {}
    for k, v in zip(KEYS, values):
        scale, offset = SCALES[k]
        x = v * scale + offset
        out[k] = math.radians(x) if k in _ANGLES else x
    return out


def myosuite_baseline() -> dict[str, float]:
    """The MyoSuite baseline as this controller's parameters (``params.py`` names and conventions)."""
    g = song_gains()
    d90 = math.pi / 2
    p = dict(P.START)
    p.update(
        theta_tgt=g["theta_tgt"],
        alpha0=d90 - g["c0"],                 # leg angle from the vertical, foot ahead > 0
        c_v=g["cv"],                          # Song's target moves with the speed: alpha_tgt = c0 - cv v
        alpha_delta=g["alpha_delta"],
        knee_sw_tgt=math.pi - g["knee_sw_tgt"], knee_tgt=math.pi - g["knee_tgt"],
        knee_off_st=math.pi - g["knee_off_st"],
        ankle_tgt=d90 - g["ankle_tgt"],       # phi_ankle = 90 deg - dorsiflexion
        tone_VAS=0.01, tone_SOL=0.01, tone_hip=0.01, tone_HAB=0.0,
        G_SOL=g["SOL_1_FG"], G_GAS=g["GAS_2_FG"], G_VAS=g["VAS_1_FG"], G_RF=g["RF_1_FG"],
        G_TA_SOL=g["TA_5_G_SOL"], K_TA=g["TA_5_PG"], K_VAS_knee=g["VAS_2_PG"], K_BFSH_knee=g["BFSH_2_PG"],
        Kp_trunk_ext=g["GLU_3_PG"], Kd_trunk_ext=g["GLU_3_DG"], Kp_trunk_flx=g["HFL_3_PG"],
        Kd_trunk_flx=g["HFL_3_DG"], r_HAM_GLU=g["HAM_3_GLU"],
        Kp_roll_hab=g["HAB_3_PG"], Kd_roll_hab=g["HAB_3_DG"], Kp_roll_had=g["HAD_3_PG"], Kd_roll_had=g["HAD_3_DG"],
        Kp_swing_hfl=g["HFL_6_PG"], Kd_swing_hfl=g["HFL_6_DG"], Kp_swing_glu=g["GLU_6_PG"],
        Kd_swing_glu=g["GLU_6_DG"], K_BFSH_flex=g["BFSH_7_PG"], Kd_BFSH_alpha=g["BFSH_7_DG_alpha"],
        Kd_RF_hold=g["RF_8_DG_knee"], K_HAM_stop=g["HAM_9_PG"], G_BFSH_HAM=g["BFSH_9_G_HAM"],
        HAM0=g["BFSH_9_HAM0"], K_hold_hip=0.5 * (g["HFL_10_PG"] + g["GLU_10_PG"]),
        K_hold_vas=g["VAS_10_PG"], K_hold_bfsh=g["BFSH_10_PG"],
    )
    return P.check(p, "the MyoSuite baseline")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="parameter file to write")
    a = ap.parse_args(argv)
    P.save(a.out, myosuite_baseline(), {"source": "MyoSuite MyoLegReflex baseline_params.txt (Song's "
                                        "loco_reflex_song2019 circuit), mapped by codesign_reflex.published"})
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
