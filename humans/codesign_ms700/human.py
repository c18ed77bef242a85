"""MS-Human-700 (LNS Group; MuJoCo Menagerie ``ms_human_700``) as a codesign Human.

The model is *not* part of this repository: pass its folder as the option ``path`` (CLI
``--human-path DIR``) or set ``CODESIGN_MS700_PATH``.  Two variants: ``locomotion``
(MS-Human-700-Locomotion.xml: legs with 100 muscles, trunk and arms welded to the pelvis) and
``full`` (MS-Human-700.xml: 700 muscles, spine, arms).

Measured facts this relies on (mujoco 4.0.1; verified numerically, see README.md):

* The XML uses ``compiler angle="radian"`` (``spec.compiler.degree`` is False after parsing).
* The root is six joints on body ``pelvis``: slides ``pelvis_tz, pelvis_ty, pelvis_tx`` then hinges
  ``pelvis_tilt`` (z), ``pelvis_list`` (x), ``pelvis_rotation`` (y), i.e. OpenSim's body-fixed
  Z-X-Y pelvis sequence.  The pelvis body frame is OpenSim's pelvis frame rotated by +90 deg about
  world x (``C`` below): the model faces +x, its right is -y, up is +z.  Canonical pelvis
  coordinates therefore map one to one onto these joints (translations minus the body offset).
* All canonical joint signs are +1: hip flexion moves the knee forward, hip adduction moves it
  medially and hip rotation turns the toes medially (both sides), knee flexion is positive (range
  0..2.4 rad), ankle dorsiflexion (positive) lifts the toes, elbow flexion is positive, and
  ``L5_S1_FE/LB/AR`` follow OpenSim's lumbar extension / bending to the right / rotation (right
  shoulder forward).
* Without its mesh files the model loses every bone mesh: 132 geoms, among them four collision
  meshes (r_pelvis, l_pelvis, sacrum, skull), and the 24 rib bodies lose all mass and inertia (they
  have no ``<inertial>``; with meshes MuJoCo infers it from the mesh volume).  Those bodies get an
  explicit, approximate inertial here (``LOST_BODY_MASS``, ``LOST_BODY_RADIUS``).
"""
from __future__ import annotations

import dataclasses
import functools
import os
import warnings
from pathlib import Path
from typing import Any, Mapping

import mujoco
import numpy as np

from codesign.interfaces import PELVIS_COORDS, CodesignError, Human, Pose
from codesign.humankit import apply_couplings, standing_height, subtree_joints, write_joint_angles

VARIANTS = {"locomotion": "MS-Human-700-Locomotion.xml", "full": "MS-Human-700.xml"}
ENV_VAR = "CODESIGN_MS700_PATH"
WHERE = ("MS-Human-700 ships with MuJoCo Menagerie: mujoco_menagerie/ms_human_700; "
         f"pass --human-path DIR or set {ENV_VAR}")

#: OpenSim axes (x forward, y up, z right) expressed in the MuJoCo world (columns): the model faces
#: +x and its right is -y.  Equal to the rotation of the pelvis body (quat 0.707107 0.707107 0 0).
C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])

#: Approximate inertial given to a body that lost *all* its geoms with the meshes and has no
#: explicit ``<inertial>`` (the 24 ribs): 20 g, a solid sphere of radius 5 cm (I = 2/5 m r^2 =
#: 2e-5 kg m^2), centred on the mean of the body's sites (its muscle attachment points lie on the
#: bone), or on the body origin if it has none.  An adult rib weighs some 10-40 g; the true value
#: (mesh volume x density 1000 kg/m^3 in the original) cannot be known without the meshes.
LOST_BODY_MASS = 0.02
LOST_BODY_RADIUS = 0.05

_LEG_JOINTS = {f"{j}_{s}": f"{j}_{s}" for s in "rl"
               for j in ("hip_flexion", "hip_adduction", "hip_rotation", "knee_angle", "ankle_angle")}
_UPPER_JOINTS = {
    "lumbar_extension": "L5_S1_FE", "lumbar_bending": "L5_S1_LB", "lumbar_rotation": "L5_S1_AR",
    **{f"shoulder_elevation_{s}": f"shoulder_elv_{s}" for s in "rl"},
    **{f"elbow_flexion_{s}": f"elbow_flexion_{s}" for s in "rl"},
    **{f"wrist_flexion_{s}": f"flexion_{s}" for s in "rl"},
}
#: ``torso`` is thoracic12: the body of the T12-L1 joint that carries the rigid thorax (T1-T12,
#: ribs, sternum, head-neck and shoulder girdle hang off it).
_SEGMENTS = {"pelvis": "pelvis", "torso": "thoracic12",
             **{f"{b}_{s}": f"{b}_{s}" for s in "rl"
                for b in ("femur", "tibia", "calcn", "humerus", "ulna", "radius")}}
#: Arm swing is sagittal: hold the plane of elevation forward.  Measured: with elv_angle = 1.4
#: rad, shoulder_elv = 0.8 moves the elbow 0.19 m forward, 0.12 m up and < 1 mm sideways
#: (elv_angle 0 is abduction: the elbow goes 0.21 m sideways).
#: shoulder_elv cannot go below 0, so backward arm swing is clipped.
_HELD = {"elv_angle_r": 1.4, "elv_angle_l": 1.4}

# ints: `np.int32(3) in (mjtJoint.mjJNT_HINGE,)` is False (the enum's __eq__ rejects numpy ints)
_HINGE_SLIDE = frozenset({int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)})


class MeshesMissingWarning(UserWarning):
    """The model's mesh files are absent; mesh assets and the geoms using them were dropped."""


@dataclasses.dataclass(frozen=True)
class CleanReport:
    """What :func:`load_spec` removed or approximated."""
    missing_meshes: tuple[str, ...] = ()
    dropped_geoms: tuple[str, ...] = ()
    dropped_contact_geoms: tuple[str, ...] = ()
    dropped_textures: tuple[str, ...] = ()
    approximated_bodies: tuple[str, ...] = ()    # got the explicit LOST_BODY_* inertial
    partial_bodies: tuple[str, ...] = ()         # lost some geoms, inertia from the remaining ones

    def line(self, label: str) -> str:
        contact = ", ".join(self.dropped_contact_geoms) or "none"
        text = (f"{label}: {len(self.missing_meshes)} mesh files absent; dropped those mesh assets and the "
                f"{len(self.dropped_geoms)} geoms using them ({len(self.dropped_contact_geoms)} collision: "
                f"{contact}); {len(self.approximated_bodies)} bodies without <inertial> lost all geoms and get "
                f"an approximate inertial of {LOST_BODY_MASS} kg each")
        if self.partial_bodies:
            text += f"; {len(self.partial_bodies)} take inertia from their remaining geoms only"
        if self.dropped_textures:
            text += f"; absent texture files dropped: {', '.join(self.dropped_textures)}"
        return text


def resolve_model_file(path: str | os.PathLike | None, variant: str) -> Path:
    """The variant's XML file: ``path`` (a folder, or one XML file) or ``$CODESIGN_MS700_PATH``."""
    if variant not in VARIANTS:
        raise CodesignError(f"unknown MS-Human-700 variant '{variant}' (known: {', '.join(VARIANTS)})")
    given = path if path not in (None, "") else os.environ.get(ENV_VAR) or None
    if given is None:
        raise CodesignError(f"MS-Human-700 model path not given; {WHERE}")
    p = Path(given).expanduser()
    f = p if p.is_file() else p / VARIANTS[variant]
    if not f.is_file():
        raise CodesignError(f"MS-Human-700 model not found: no {f.name} in {p}; {WHERE}")
    return f.resolve()


def _file_of(spec, name: str, meshdir: str) -> Path:
    p = Path(name)
    return p if p.is_absolute() else Path(spec.modelfiledir) / meshdir / p


def load_spec(model_file: Path) -> tuple[Any, CleanReport]:
    """Parse the XML with MjSpec; drop mesh assets whose files are absent, the geoms that use
    them (only those) and absent textures; give bodies that lost all their mass an approximate
    inertial; put a floor plane at z = 0.  Returns the spec and what was changed."""
    try:
        spec = mujoco.MjSpec.from_file(str(model_file))
    except ValueError as exc:
        raise CodesignError(f"cannot read {model_file}: {str(exc).splitlines()[0]}; {WHERE}") from None
    missing = [m for m in spec.meshes
               if m.file and not _file_of(spec, m.file, spec.compiler.meshdir).is_file()]
    names = {m.name for m in missing}
    doomed = [g for g in spec.geoms if g.type == mujoco.mjtGeom.mjGEOM_MESH and g.meshname in names]
    dropped = [g.name or f"<{g.meshname}>" for g in doomed]
    contact = [g.name or f"<{g.meshname}>" for g in doomed if g.contype or g.conaffinity]
    touched = {}
    for g in doomed:
        touched.setdefault(g.parent.name, g.parent)
    for g in doomed:
        spec.delete(g)
    for m in missing:
        spec.delete(m)
    textures = [t for t in spec.textures
                if t.file and not _file_of(spec, t.file, spec.compiler.texturedir).is_file()]
    for t in textures:
        for mat in spec.materials:
            if t.name in list(mat.textures):
                mat.textures = ["" if x == t.name else x for x in mat.textures]
        spec.delete(t)
    approx, partial = [], []
    for name, body in touched.items():
        if body.explicitinertial:
            continue
        if len(body.geoms):
            partial.append(name)
            continue
        sites = [np.asarray(s.pos, float) for s in body.sites]
        body.explicitinertial = True
        body.mass = LOST_BODY_MASS
        body.ipos = np.mean(sites, axis=0) if sites else np.zeros(3)
        body.iquat = [1.0, 0.0, 0.0, 0.0]
        body.inertia = [0.4 * LOST_BODY_MASS * LOST_BODY_RADIUS**2] * 3
        approx.append(name)
    _flat_floor(spec)
    return spec, CleanReport(tuple(sorted(names)), tuple(dropped), tuple(contact),
                             tuple(t.name for t in textures), tuple(approx), tuple(partial))


def _flat_floor(spec) -> None:
    """One plane at z = 0 named ``floor`` (any world plane the file has is replaced)."""
    for geom in list(spec.worldbody.geoms):
        if geom.type == mujoco.mjtGeom.mjGEOM_PLANE:
            spec.delete(geom)
    floor = spec.worldbody.add_geom()
    floor.name = "floor"
    floor.type = mujoco.mjtGeom.mjGEOM_PLANE
    floor.size = [0, 0, 0.05]
    floor.pos = [0, 0, 0]
    floor.contype, floor.conaffinity, floor.condim = 1, 1, 3
    floor.friction = [1.0, 0.005, 0.0001]
    floor.rgba = [0.8, 0.8, 0.8, 1]


# Cleaning costs 1-3 s (MjSpec.delete is slow); it is done once per file per process and each
# build_spec returns a copy (a few ms).  This is also what makes the warning appear once.
_TEMPLATES: dict[tuple[str, float], tuple[Any, CleanReport]] = {}


def _template(model_file: Path, label: str):
    key = (str(model_file), model_file.stat().st_mtime)
    if key not in _TEMPLATES:
        spec, report = load_spec(model_file)
        if report.missing_meshes:
            warnings.warn(report.line(f"{label} at {model_file.parent}"), MeshesMissingWarning, stacklevel=3)
        _TEMPLATES[key] = (spec, report)
    return _TEMPLATES[key]


class MSHuman700(Human):
    """MS-Human-700 from a local copy of the model (nothing is downloaded or copied).

    ``path``: the ``ms_human_700`` folder of MuJoCo Menagerie (or one of its XML files); default
    ``$CODESIGN_MS700_PATH``.  ``variant``: ``"locomotion"`` or ``"full"``."""

    #: The six root joints in qpos order; ``root_joint`` is the first, so its dofadr starts them.
    root_joints = ("pelvis_tz", "pelvis_ty", "pelvis_tx", "pelvis_tilt", "pelvis_list", "pelvis_rotation")
    root_joint = "pelvis_tz"

    def __init__(self, path: str | os.PathLike | None = None, variant: str = "locomotion",
                 name: str | None = None):
        self.variant = variant
        self.model_file = resolve_model_file(path, variant)
        self.name = name or ("ms_human_700" if variant == "locomotion" else f"ms_human_700_{variant}")

    # -- model -------------------------------------------------------------------------------
    def build_spec(self):
        spec, _ = _template(self.model_file, f"MS-Human-700 ({self.variant})")
        return spec.copy()

    @property
    def clean_report(self) -> CleanReport:
        return _template(self.model_file, f"MS-Human-700 ({self.variant})")[1]

    @functools.cached_property
    def _compiled(self):
        try:
            return self.build_spec().compile()
        except ValueError as exc:
            raise CodesignError(f"MS-Human-700 ({self.variant}) does not compile: "
                                f"{str(exc).splitlines()[0]}") from None

    @functools.cached_property
    def joint_map(self) -> Mapping[str, str]:
        m = self._compiled
        names = {m.joint(i).name for i in range(m.njnt)}
        return {k: v for k, v in {**_LEG_JOINTS, **_UPPER_JOINTS}.items() if v in names}

    @functools.cached_property
    def segment_map(self) -> Mapping[str, str]:
        m = self._compiled
        names = {m.body(i).name for i in range(m.nbody)}
        return {k: v for k, v in _SEGMENTS.items() if v in names}

    # -- poses -------------------------------------------------------------------------------
    def set_pose(self, model, data, pose: Pose) -> None:
        ids = subtree_joints(model, self.root_joint)
        for j in ids:  # every human hinge/slide to neutral first (device DoFs untouched)
            if int(model.jnt_type[j]) in _HINGE_SLIDE:
                data.qpos[model.jnt_qposadr[j]] = model.qpos0[model.jnt_qposadr[j]]
                data.qvel[model.jnt_dofadr[j]] = 0.0
        for name, value in _HELD.items():
            j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if j >= 0:
                data.qpos[model.jnt_qposadr[j]] = value
        write_joint_angles(self, model, data, pose)
        apply_couplings(model, data, set(ids))
        # Root: the six joints are OpenSim's pelvis coordinates (translations offset by the body
        # position, which is not at the origin: the pelvis body sits at z = 0.95 m).
        pelvis = model.jnt_bodyid[model.joint(self.root_joint).id]
        offset = C.T @ model.body_pos[pelvis]
        p, v = pose.pelvis, pose.pelvis_velocities
        for i, coord in enumerate(PELVIS_COORDS):
            j = model.joint(coord)
            if coord in p:
                value = p[coord]
            else:  # a pose without a height stands on the floor
                value = self._standing_height if coord == "pelvis_ty" else 0.0
            data.qpos[j.qposadr[0]] = value - offset[i] if i < 3 else value
            data.qvel[j.dofadr[0]] = v.get(coord, 0.0)
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)

    def root_dofs(self, model) -> np.ndarray:
        """DoF indices of the six root joints in PELVIS_COORDS order (tx, ty, tz, tilt, list, rot)."""
        return np.array([model.joint(c).dofadr[0] for c in PELVIS_COORDS], int)

    @functools.cached_property
    def _standing_height(self) -> float:
        return standing_height(self, self._compiled)

    def default_pose(self) -> Pose:
        return Pose(joints={}, pelvis={"pelvis_ty": self._standing_height})

    def info(self) -> dict[str, Any]:
        m, r = self._compiled, self.clean_report
        return {"name": self.name, "variant": self.variant, "model_file": str(self.model_file),
                "muscles": int(m.nu), "tendons": int(m.ntendon), "bodies": int(m.nbody),
                "joints": int(m.njnt), "dofs": int(m.nv), "equalities": int(m.neq),
                "geoms": int(m.ngeom), "mass_kg": float(m.body_subtreemass[0]),
                "missing_meshes": len(r.missing_meshes), "dropped_geoms": len(r.dropped_geoms),
                "dropped_contact_geoms": list(r.dropped_contact_geoms),
                "approximated_bodies": len(r.approximated_bodies),
                "approximated_mass_kg": LOST_BODY_MASS * len(r.approximated_bodies),
                "mass_note": ("mesh files present: mass as authored" if not r.missing_meshes else
                              "mesh files absent: the authored mass with meshes is unknown here; "
                              f"{len(r.approximated_bodies)} bodies carry an approximate "
                              f"{LOST_BODY_MASS} kg each")}


