"""The episode record's schema: every array ``rollout`` records, with its shape, unit and meaning.

T is the number of recorded samples; J the human's joints (meta ``human_joints``), M its muscles
(meta ``muscles``), P the paired human/device joints (meta ``pairs``), S the strap groups (meta
``strap_groups``), K the load joints (meta ``load_joints``), U the upper-body load joints (meta
``upper_load_joints``), O the task's objects (meta ``objects``), C the couplings (meta
``couplings``), A the device's actuators and D its degrees of freedom (world-placed devices).
Angles are the canonical joint angles (radians; ``human.joint_sign`` applied), forces N, moments
N m, positions m, in the world frame unless stated.  ``when`` says which episodes have the key.

A controller's ``extras()`` are recorded as ``human_<name>`` / ``device_<name>`` (T, ...), NaN where
it gave no value.  Plugins read it as ``codesign.api.RECORD``; ``tests/test_record_schema.py`` checks rollout keeps to it."""
from __future__ import annotations

#: key -> (shape, unit, meaning, when)
RECORD = {
    "t": ("(T,)", "s", "reference time of the sample", "always"),
    "human_q": ("(T, J)", "rad", "human joint angles", "always"),
    "human_qd": ("(T, J)", "rad/s", "human joint velocities", "always"),
    "ref_q": ("(T, J)", "rad", "reference joint angles, clipped to each joint's range", "with a reference"),
    "ref_qd": ("(T, J)", "rad/s", "reference joint velocities", "with a reference"),
    "act": ("(T, M)", "1", "muscle activations", "always"),
    "excitation": ("(T, M)", "1", "muscle excitations (the controls)", "always"),
    "muscle_force": ("(T, M)", "N", "muscle-tendon forces (tension > 0)", "always"),
    "muscle_length": ("(T, M)", "m", "muscle-tendon lengths", "always"),
    "muscle_velocity": ("(T, M)", "m/s", "muscle-tendon lengthening velocities", "always"),
    "aid": ("(T, 6)", "N, N m", "the human controller's balance aid on the root (force, moment)", "always"),
    "root_pos": ("(T, 3)", "m", "pelvis position", "always"),
    "root_vel": ("(T, 6)", "m/s, rad/s", "root body origin's linear and angular velocity", "always"),
    "head_pos": ("(T, 3)", "m", "head position (torso, else pelvis, without a head)", "always"),
    "limit_torque": ("(T, J)", "N m", "torque of each joint's range limit (>= 0)", "always"),
    "grf": ("(T, 2, 3)", "N", "ground reaction force on each foot [right, left]", "always"),
    "foot_pos": ("(T, 2, 3)", "m", "each foot's heel (calcaneus origin) [right, left]; NaN without one",
                 "always"),
    "joint_load": ("(T, K, 6)", "N, N m", "intersegmental force and moment about the joint anchor", "always"),
    "joint_contact_load": ("(T, K, 6)", "N, N m", "the same with the muscle forces crossing the joint "
                           "(a joint contact estimate)", "always"),
    "upper_joint_load": ("(T, U, 6)", "N, N m", "intersegmental loads of shoulder, elbow, lumbar",
                         "a human with upper-body load joints"),
    "upper_joint_contact_load": ("(T, U, 6)", "N, N m", "their joint contact estimates",
                                 "a human with upper-body load joints"),
    "device_q": ("(T, P)", "rad", "device joint angles of the paired joints", "a worn device"),
    "device_qd": ("(T, P)", "rad/s", "their velocities", "a worn device"),
    "device_torque": ("(T, P)", "N m", "their actuator torques", "a worn device"),
    "axis_human": ("(T, P, 3)", "1", "world axis of each paired human joint", "a worn device"),
    "anchor_human": ("(T, P, 3)", "m", "its anchor", "a worn device"),
    "axis_device": ("(T, P, 3)", "1", "world axis of each paired device joint", "a worn device"),
    "anchor_device": ("(T, P, 3)", "m", "its anchor", "a worn device"),
    "strap_tension": ("(T, S)", "N", "strap tension per strap group", "an interface"),
    "object_pos": ("(T, O, 3)", "m", "task object positions", "a task with objects"),
    "object_quat": ("(T, O, 4)", "1", "their orientations (w, x, y, z)", "a task with objects"),
    "coupling_force": ("(T, C, 3)", "N", "force of each hand coupling", "a task with objects"),
    "device_actuator_force": ("(T, A)", "N or N m", "a world-placed device's actuator forces",
                              "a world-placed device"),
    "device_dof_q": ("(T, D)", "rad or m", "its joint positions", "a world-placed device"),
}
#: prefixes of the controllers' recorded extras
EXTRA_PREFIXES = ("human_", "device_")


def declared(key: str) -> bool:
    """A key the schema declares, or a controller's extra."""
    return key in RECORD or key.startswith(EXTRA_PREFIXES)
