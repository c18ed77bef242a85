"""The five contracts every plugin implements: Human, Device, Interface, Controller, Objective
(plus Task, which supplies the reference motion).

Conventions shared by all of them
---------------------------------
* World frame: z up, floor plane at z = 0.  Models may face any direction; a Human says which.
* Canonical joint names (OpenSim style, radians, flexion positive):
  ``hip_flexion_r, hip_adduction_r, hip_rotation_r, knee_angle_r (flexion > 0), ankle_angle_r
  (dorsiflexion > 0), lumbar_extension, lumbar_bending, lumbar_rotation, shoulder_elevation_r,
  elbow_flexion_r`` and the ``_l`` twins.  A Human maps them to its own joints.
* Canonical segment names: ``pelvis, torso, femur_r, tibia_r, calcn_r, humerus_r, ulna_r, radius_r``
  and ``_l`` twins, and the hands ``hand_r, hand_l`` (:data:`HAND_SEGMENTS`).  A Human maps them to
  its own bodies.
* Devices either ride on segments (``Device.mounts``, a wearable) or stand in the world
  (``Device.placement``, a collaborative robot, in the human's heading frame).  A Task may add rigid
  objects (``Task.objects``: :class:`TaskObject`) coupled to human and device hands
  (:class:`Coupling`: tension-only straps, or connect / weld equalities switchable by ``eq_active``).
* Canonical pelvis coordinates (OpenSim): ``pelvis_tx`` forward, ``pelvis_ty`` up, ``pelvis_tz``
  right (m); ``pelvis_tilt, pelvis_list, pelvis_rotation`` (rad).  A Human turns them into root qpos.

Human motor controllers and device controllers share the one :class:`Controller` contract; they
differ only in ``role`` ("human" or "device"), which tells the rollout which actuators they own.
"""
from __future__ import annotations

import abc
import dataclasses
from typing import Any, Mapping, Sequence

import numpy as np

from .errors import CodesignError  # noqa: F401  (re-exported: plugins import it from here)

MAJOR_JOINTS = (
    "hip_flexion_r", "hip_adduction_r", "hip_rotation_r", "knee_angle_r", "ankle_angle_r",
    "hip_flexion_l", "hip_adduction_l", "hip_rotation_l", "knee_angle_l", "ankle_angle_l",
    "lumbar_extension", "lumbar_bending", "lumbar_rotation",
    "shoulder_elevation_r", "elbow_flexion_r", "shoulder_elevation_l", "elbow_flexion_l",
)
SEGMENTS = (
    "pelvis", "torso", "femur_r", "tibia_r", "calcn_r", "humerus_r", "ulna_r", "radius_r",
    "femur_l", "tibia_l", "calcn_l", "humerus_l", "ulna_l", "radius_l",
)
#: Canonical hand segments (a Human maps them to a body in the hand, e.g. myo_sim's capitate); kept
#: out of SEGMENTS so code that iterates SEGMENTS is unchanged.
HAND_SEGMENTS = ("hand_r", "hand_l")
PELVIS_COORDS = ("pelvis_tx", "pelvis_ty", "pelvis_tz", "pelvis_tilt", "pelvis_list", "pelvis_rotation")


@dataclasses.dataclass(frozen=True)
class Dimension:
    """One named, bounded design dimension.  ``kind`` is "structure" or "control".

    ``needs``: canonical joints the dimension acts through; when the composed device pairs none of
    them (an arm module's dimensions on a human without arms) the setup leaves the dimension out
    of the design space, so no optimizer searches a direction that changes nothing."""
    name: str
    unit: str
    lower: float
    upper: float
    default: float
    kind: str
    doc: str = ""
    needs: tuple[str, ...] = ()

    def __post_init__(self):
        if not (self.lower <= self.default <= self.upper):
            raise ValueError(f"{self.name}: default {self.default} outside [{self.lower}, {self.upper}]")


@dataclasses.dataclass(frozen=True)
class Pose:
    """A whole-body pose in canonical coordinates (radians, metres); missing joints stay neutral."""
    joints: Mapping[str, float]
    pelvis: Mapping[str, float]
    joint_velocities: Mapping[str, float] = dataclasses.field(default_factory=dict)
    pelvis_velocities: Mapping[str, float] = dataclasses.field(default_factory=dict)


class Human(abc.ABC):
    """A musculoskeletal human model.

    Contract: ``build_spec`` returns a *fresh* MjSpec each call (MjSpec.attach consumes specs), with a
    floor plane at z = 0, muscles as actuators, and no device.  ``joint_map``/``segment_map`` name the
    model's joints/bodies for the canonical names it supports (unsupported ones are simply absent).
    """
    name: str = "human"
    #: Name of the free root joint.
    root_joint: str = "root"

    @abc.abstractmethod
    def build_spec(self):
        """Return a new ``mujoco.MjSpec`` of the human standing on a floor at z = 0."""

    @property
    @abc.abstractmethod
    def joint_map(self) -> Mapping[str, str]:
        """Canonical joint name -> model joint name."""

    @property
    @abc.abstractmethod
    def segment_map(self) -> Mapping[str, str]:
        """Canonical segment name -> model body name."""

    @abc.abstractmethod
    def set_pose(self, model, data, pose: Pose) -> None:
        """Write qpos/qvel for ``pose`` (root included; coupled joints satisfy their equality
        constraints) and run forward kinematics.  Must not touch device DoFs."""

    @abc.abstractmethod
    def default_pose(self) -> Pose:
        """A standing pose with both feet on the floor."""

    def joint_sign(self, canonical: str) -> float:
        """Model joint angle = sign * canonical angle: -1 where a model flips an axis, any other factor
        where one model joint spreads a canonical angle over several coupled ones (recorders divide)."""
        return 1.0

    def foot_geoms(self, model) -> list[int]:
        """Collision geoms on both feet (the calcn segments and their descendants)."""
        from . import modeltools   # MuJoCo: imported on use, so a plugin defining its classes costs nothing to list
        return modeltools.foot_geoms(model, self.segment_map, self.name)

    def body_weight(self, model) -> float:
        """Body weight in newtons of the human's bodies (subtree of its root body)."""
        root_body = model.jnt_bodyid[model.joint(self.root_joint).id]
        return float(model.body_subtreemass[root_body] * -model.opt.gravity[2])

    def muscle_masses(self, model) -> Mapping[str, float]:
        """Muscle (actuator name) -> its mass in kg where the human knows it from anatomy, on the
        compiled ``model`` (a scaled body's own).  The metabolic model's heat terms scale with these
        masses; a muscle not named gets the model's formula (``metabolics.muscle_parameters``)."""
        return {}

    def info(self) -> dict[str, Any]:
        return {"name": self.name}


@dataclasses.dataclass(frozen=True)
class Attachment:
    """Where a device cuff couples to a human segment.

    ``cuff_body``: device body name; ``segment``: canonical human segment; ``sites``: the cuff's
    strap anchor sites (device side).  The Interface decides how the human side is anchored."""
    name: str
    cuff_body: str
    segment: str
    sites: tuple[str, ...]
    #: inward radial offset (m) from each cuff site to its human-side anchor, and tangential twist (rad)
    depth: float = 0.02
    twist: float = 0.25


@dataclasses.dataclass(frozen=True)
class JointPair:
    """A device joint that is meant to coincide with a human joint (for alignment metrics and PD)."""
    canonical: str          # canonical human joint, e.g. "hip_flexion_r"
    device_joint: str       # device joint name in the composed model (prefix included)
    actuator: str | None    # device actuator driving it, None for passive joints


class Device(abc.ABC):
    """A wearable or collaborative robot.

    Contract: ``build(geometry, structure)`` returns either a ``mujoco.MjSpec`` or an MJCF XML string
    (so a device may be written with dm_control.mjcf and passed as ``to_xml_string()``).  Names in
    the returned model must be unprefixed; the composer attaches it with prefix ``<device name>_``
    and every name the device reports afterwards (``pairs``, ``attachments``) is unprefixed too.
    ``geometry`` is a :class:`HumanGeometry` of the human at its neutral pose, so a device can size
    its links and align its joints to this particular body.
    """
    name: str = "device"

    @abc.abstractmethod
    def build(self, geometry: "HumanGeometry", structure: Mapping[str, float]):
        """Return MjSpec or MJCF XML text of the device (free-floating modules)."""

    def structure_space(self) -> Sequence[Dimension]:
        """Structural design dimensions (applied symmetrically to both sides)."""
        return ()

    #: name of the controller plugin used when none is asked for (its ``parameter_space`` gives the
    #: control dimensions of the design vector)
    default_controller: str | None = None

    def pairs(self) -> Sequence[JointPair]:
        return ()

    def attachments(self) -> Sequence[Attachment]:
        return ()

    @abc.abstractmethod
    def mounts(self) -> Mapping[str, str]:
        """Free module root body -> canonical human segment it rides on.  At reset each root is
        placed at its segment's world frame (the device builds its geometry in that frame)."""

    def apply_structure(self, model, prefix: str, structure: Mapping[str, float],
                        geometry: "HumanGeometry") -> bool:
        """Apply structural values to the compiled model in place; return False if a rebuild
        (recompile) is needed instead.  Default: always rebuild."""
        return False

    # -- world-placed devices (collaborative robots); the defaults keep a wearable device as it was --
    def placement(self, geometry: "HumanGeometry", structure: Mapping[str, float]) -> "Placement | None":
        """Where the device's root sits in the world, or None (a wearable: its modules ride on the
        segments named by ``mounts``).  A world-placed device returns a :class:`Placement` in the
        human's heading frame; the composer attaches the device's worldbody at that pose (a fixed
        base; a mobile base adds its own slide/hinge joints below it)."""
        return None

    def reset_pose(self, structure: Mapping[str, float]) -> Mapping[str, float]:
        """Device joint (unprefixed name) -> qpos written at every reset, before ``reach``."""
        return {}

    def hand_sites(self) -> Mapping[str, str]:
        """Canonical hand name ("hand_r", "hand_l") -> device site (unprefixed) that grips an object."""
        return {}

    def reach(self, model, data, prefix: str, targets: Mapping[str, np.ndarray]) -> None:
        """At reset, after the objects are placed: move the device's joints so that each hand site
        (``hand_sites``) comes close to its world target (e.g. inverse kinematics).  Default: no-op."""


@dataclasses.dataclass
class HumanGeometry:
    """The human at its neutral pose (all canonical angles 0, standing), measured on the compiled
    human alone: world poses of segments and world anchors/axes of canonical joints.  A device sizes
    its links and aligns its joints with these; helpers express points/directions in a segment frame.
    ``outward[side]`` is the world unit vector pointing away from the body midline on that side."""
    segment_pos: dict[str, np.ndarray]
    segment_rot: dict[str, np.ndarray]       # world <- segment rotation (3x3)
    joint_anchor: dict[str, np.ndarray]
    joint_axis: dict[str, np.ndarray]
    outward: dict[str, np.ndarray]
    up: np.ndarray
    forward: np.ndarray

    def point_in(self, segment: str, world_point) -> np.ndarray:
        return self.segment_rot[segment].T @ (np.asarray(world_point) - self.segment_pos[segment])

    def dir_in(self, segment: str, world_dir) -> np.ndarray:
        return self.segment_rot[segment].T @ np.asarray(world_dir)


@dataclasses.dataclass(frozen=True)
class Placement:
    """A world pose in the human's heading frame at its neutral pose: ``forward`` (m, along
    HumanGeometry.forward from the pelvis), ``right`` (m, along outward["r"]), ``up`` (m above the
    floor) and ``yaw`` (rad about up; 0 = the device's +x along the human's forward, pi = facing the
    human).  :func:`world_pose` turns it into (pos, quat)."""
    forward: float
    right: float
    up: float
    yaw: float = 0.0

    def world_pose(self, geometry: "HumanGeometry") -> tuple[np.ndarray, np.ndarray]:
        f, r, u = geometry.forward, geometry.outward["r"], geometry.up
        origin = geometry.segment_pos["pelvis"] - (geometry.segment_pos["pelvis"] @ u) * u
        pos = origin + self.forward * f + self.right * r + self.up * u
        heading = np.arctan2(f[1], f[0]) + self.yaw
        quat = np.array([np.cos(heading / 2), 0.0, 0.0, np.sin(heading / 2)])
        return pos, quat


@dataclasses.dataclass(frozen=True)
class Coupling:
    """A link between a hand and a task object's handle site.

    ``party``: "human" (``hand`` is a canonical human segment, e.g. "hand_r") or "device" (``hand``
    is a key of ``Device.hand_sites``).  ``kind``: "straps" (compliant tension-only tendons, like the
    exo cuffs: ``stiffness`` N/m and ``damping`` N s/m per strap; their tensions are the hand
    forces), "connect" (a soft ball equality: position only) or "weld" (position and orientation);
    equalities use ``solref`` and start active unless ``active`` is False (``data.eq_active``
    switches them: grasp / release)."""
    name: str
    party: str
    hand: str
    site: str                   # the object's handle site (unprefixed, as in TaskObject.sites)
    kind: str = "straps"
    stiffness: float = 4000.0
    damping: float = 5.0
    prestrain: float = 0.05
    solref: tuple[float, float] = (0.02, 1.0)
    active: bool = True


@dataclasses.dataclass(frozen=True)
class TaskObject:
    """A rigid object that is part of a task (e.g. a box with handles).

    ``build()`` returns an MjSpec or MJCF XML whose worldbody holds one free body ``body``; the
    composer attaches it with prefix ``<name>_`` and puts that body at ``pos`` / ``quat`` (world) at
    every reset.  ``sites`` are its handle sites (unprefixed); ``couplings`` link them to hands."""
    name: str
    build: Any                  # callable () -> MjSpec | str
    body: str
    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    sites: tuple[str, ...] = ()
    couplings: tuple[Coupling, ...] = ()
    #: linear velocity (world, m/s) at reset, e.g. a box carried by a walking human
    vel: tuple[float, float, float] = (0.0, 0.0, 0.0)


class Interface(abc.ABC):
    """How a device is coupled to a human (compliant straps, rigid welds, ...).

    ``add(spec, device_prefix, attachments, human)`` edits the composed spec (adds sites, tendons or
    equalities).  ``fit(model, data, ctx)`` is called at every reset once human and device are placed:
    it anchors the human side where the cuff sits now (so straps start at their rest length).
    ``tensions(model, data)`` returns one force per coupling element (N, >= 0 for straps) and
    ``groups()`` maps each element to its attachment name.
    """
    name: str = "interface"

    @abc.abstractmethod
    def add(self, spec, device_prefix: str, attachments: Sequence[Attachment], human: Human) -> None: ...

    @abc.abstractmethod
    def fit(self, model, data, ctx: "SimContext") -> None: ...

    @abc.abstractmethod
    def tensions(self, model, data) -> np.ndarray: ...

    @abc.abstractmethod
    def groups(self) -> list[str]: ...


@dataclasses.dataclass
class SimContext:
    """Everything a controller may look at, built once per compiled model by the composer."""
    model: Any
    human: Human
    device: Device | None
    device_prefix: str
    reference: "Reference | None"
    #: canonical joint -> model joint id (human joints present in this model)
    human_joints: dict[str, int]
    #: actuator ids that belong to the human (muscles) and to the device (motors)
    human_actuators: np.ndarray
    device_actuators: np.ndarray
    #: DoF indices of the human (root included) and of the device
    human_dofs: np.ndarray
    device_dofs: np.ndarray
    pairs: list[JointPair]
    body_weight: float
    options: dict = dataclasses.field(default_factory=dict)
    #: task objects in this model: name -> (object, prefixed free body name); empty without objects
    objects: dict = dataclasses.field(default_factory=dict)
    #: floor height (m) under a world point (x, y); None: the flat floor at z = 0
    ground_height: Any = None


class Controller(abc.ABC):
    """A controller writes ``data.ctrl`` for the actuators of its role, once per control step.

    ``role`` is "human" (owns ``ctx.human_actuators``; may also apply an explicit, bounded balance aid
    through ``data.qfrc_applied`` on the root DoFs and must report it via ``aid()``) or "device"
    (owns ``ctx.device_actuators``).  Controllers never step the physics; the rollout does.
    ``parameters`` are the controller's design dimensions (the optimizer sets them by name).
    """
    role: str = "device"
    name: str = "controller"

    def parameter_space(self) -> Sequence[Dimension]:
        return ()

    def set_parameters(self, values: Mapping[str, float]) -> None:
        pass

    def parameter_values(self) -> dict[str, float]:
        """Every parameter's current value, the searched ones (``parameter_space``) and any held
        fixed: what a parameter file must hold to reproduce this controller."""
        return {d.name: float(d.default) for d in self.parameter_space()}

    def bind(self, human) -> None:
        """Called once by the setup with the human a human controller will drive, before its design
        space is read: a controller may choose defaults for that body (a reflex walker its file)."""

    @abc.abstractmethod
    def reset(self, ctx: SimContext, data, t0: float) -> None: ...

    @abc.abstractmethod
    def __call__(self, ctx: SimContext, data, t: float) -> None: ...

    def aid(self) -> np.ndarray:
        """Balance-aid wrench [fx, fy, fz, mx, my, mz] applied at the last call (world, N / N m)."""
        return np.zeros(6)

    def extras(self) -> dict[str, float]:
        """Diagnostics of the last call, name -> number (e.g. solver iterations).  The recorder
        stores each as a per-step array ``<role>_<name>`` (``human_qp_iterations``)."""
        return {}

    def start_time(self, reference: "Reference") -> float | None:
        """Where in ``reference`` an episode starts when the command names no start: None (the
        default) for the reference's mid-stance; a controller fitted from another start (a reflex
        walker fitted from each variant's t = 0) says so."""
        return None


class Reference(abc.ABC):
    """A periodic reference motion in canonical coordinates.  ``phase``: where in its cycle the
    reference starts, a fraction of ``period`` (trials of one file start at different phases)."""
    period: float
    name: str = "reference"
    phase: float = 0.0

    @abc.abstractmethod
    def pose(self, t: float) -> Pose:
        """Pose (angles and velocities) at time t (s); periodic with ``period``."""

    def mid_stance_time(self, samples: int = 100) -> float:
        """Reference time (s, within the first period) at which the pelvis is highest: mid-stance,
        single support on a flat foot, with no vertical speed.  An episode started there carries
        its weight from the first step; one started at a heel strike starts with the swing heel
        above the floor and the body in the air, and lands at up to 1.8 BW.  0 when the
        reference has no period or no pelvis height (``pelvis_ty``, canonical: vertical)."""
        period = float(getattr(self, "period", 0.0) or 0.0)
        if period <= 0:
            return 0.0
        ts = [period * k / samples for k in range(samples)]
        heights = [self.pose(t).pelvis.get("pelvis_ty") for t in ts]
        if any(h is None for h in heights):
            return 0.0
        return ts[max(range(samples), key=heights.__getitem__)]

    def accelerations(self, t: float) -> dict[str, float]:
        """Canonical joint accelerations at t (rad/s^2); default by central differences."""
        h = 1e-3
        a, b = self.pose(t + h).joint_velocities, self.pose(t - h).joint_velocities
        return {k: (a[k] - b[k]) / (2 * h) for k in a}


@dataclasses.dataclass(frozen=True)
class Ground:
    """The floor a task lays for its episodes: flat at z = 0 up to ``at_m`` along the
    walking direction (the human's forward, measured from the world origin, where the built-in
    gait's pelvis is at t = 0), and beyond it ``step_m`` higher (< 0: a step down) and rising at
    ``slope_deg`` (< 0: downhill).  Episodes start on the flat part.  Laid as boxes, also when
    flat (``Ground()``: the baseline to compare a terrain with; see ``codesign.sim.compose``)."""
    at_m: float = 2.0
    step_m: float = 0.0
    slope_deg: float = 0.0

    def __post_init__(self):
        for name, lo, hi in (("at_m", 0.0, 100.0), ("step_m", -0.3, 0.3), ("slope_deg", -20.0, 20.0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) or not lo <= v <= hi:
                raise CodesignError(f"ground: {name} must be a number in {lo:g}..{hi:g}, got {v!r}")

    def height(self, s: float) -> float:
        """Floor height (m) at ``s`` m along the walking direction."""
        if s < self.at_m:
            return 0.0
        return self.step_m + (s - self.at_m) * float(np.tan(np.radians(self.slope_deg)))


class Task(abc.ABC):
    """A task provides reference motions (trials) and episode settings."""
    name: str = "task"

    @abc.abstractmethod
    def references(self, human: Human, options: Mapping[str, Any]) -> list[Reference]:
        """One or more reference variants (e.g. 10 trials); episodes pick one and a start phase."""

    def default_duration(self) -> float:
        return 2.0

    def default_warmup(self) -> float:
        """Seconds at the start of each optimization episode that are simulated but left out of the
        objective (the start-up transient after reset); ``codesign run --warmup`` overrides it."""
        return 0.0

    def default_objective(self) -> str:
        """The objective plugin ``codesign run`` / ``compare`` use for this task when none is named:
        by default the one the installed plugins name (hook ``codesign_defaults``)."""
        from . import registry
        return registry.default("objective")

    def objects(self, human: Human, geometry: "HumanGeometry") -> Sequence[TaskObject]:
        """Rigid objects of the task (a box to carry...) with their hand couplings; default none."""
        return ()

    def ground(self, options: Mapping[str, Any] | None = None) -> Ground | None:
        """The floor the task's episodes walk on with these task options (:class:`Ground`); None:
        the human's own flat floor."""
        return None

    def report_figures(self, episodes: Mapping[str, tuple[Mapping[str, np.ndarray], Mapping[str, Any]]],
                       out_dir) -> list[tuple[str, str]]:
        """The task's own figures for ``codesign report``: ``episodes`` maps a design name ("default",
        "optimized") to one recorded episode (record, meta) of it from t0 = 0, simulated when first
        read; write the figures into ``out_dir`` and return (title, file name) pairs in report order.
        Default: none (and nothing is simulated)."""
        return []


class Objective(abc.ABC):
    """Maps an episode record (keys in :mod:`codesign.analysis.metrics`) to named cost terms and a
    total.  ``baseline`` is the default design's terms (the optimizer's first evaluation)."""
    name: str = "objective"
    #: terms that add up over an evaluation's trials (e.g. the distance walked) instead of being
    #: averaged: an evaluation of several trials reports their sum
    summed_terms: tuple[str, ...] = ()

    @abc.abstractmethod
    def terms(self, record: Mapping[str, np.ndarray], meta: Mapping[str, Any]) -> dict[str, float]: ...

    @abc.abstractmethod
    def total(self, terms: Mapping[str, float], baseline: Mapping[str, float] | None) -> float: ...

    def penalty(self, fraction_survived: float) -> float:
        """Finite cost of a failed episode (fall, divergence, crash) that ended after
        ``fraction_survived`` of its duration; must exceed any feasible total."""
        return 1e3

    def failure_total(self, terms: Mapping[str, float], fraction_survived: float) -> float:
        """What the optimizer is told for a failed episode, given the terms measured up to the failure
        (possibly empty or NaN): by default :meth:`penalty`.  An objective may grade failures by more
        than the time survived (e.g. the distance walked before a fall); it must stay above any
        feasible total."""
        return self.penalty(fraction_survived)

    def term_info(self) -> dict[str, tuple[str, str]]:
        """cost term -> (label, unit), for reports and plots: the terms ``total`` weighs."""
        return {}

    def diagnostic_info(self) -> dict[str, tuple[str, str]]:
        """Other entries of ``terms`` (recorded with each evaluation, in no total) -> (label, unit)."""
        return {}

    def pareto_terms(self) -> list[str] | None:
        """The cost terms a multi-objective run (``codesign run --pareto``) trades off by default;
        None: every term ``total`` weighs."""
        return None
