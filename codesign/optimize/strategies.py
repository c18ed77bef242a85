"""The optimization strategies, in one place (no heavy imports: the command line reads them).

co searches every device dimension; control and structure only theirs (the others frozen at their
defaults); staged runs structure first, then co from the best structure found
(:func:`codesign.optimize.engine.stage_plan`).  human searches the human controller's own parameters
with the device fixed (fitting a reflex walker, or its re-fit under a device); joint searches device
and human together (when the designer's cost is the human's own: min over device of min over gait
in one search); joint_control and joint_structure search the human with only the device's
controller or only its structure (human-in-the-loop tuning of a profile is joint_control)."""

STRATEGIES = ("co", "control", "structure", "staged", "human", "joint", "joint_control", "joint_structure")
#: the strategies that search the human's own parameters with the device's
JOINT = ("joint", "joint_control", "joint_structure")
