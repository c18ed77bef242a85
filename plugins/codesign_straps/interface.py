"""How a device couples to the human: compliant strap tendons (default) or rigid welds.

Straps: one spatial tendon per cuff site, from the cuff site to an anchor site on the human segment
placed ``depth`` further in (towards the segment axis) and inclined by ``twist`` alternately
tangentially and axially, so a cuff resists torsion and sliding as well as radial pull (four radial
straps per cuff were torsionally soft: a module drifted 11-35 deg, notes).  A tendon with
``springlength = [0, L_rest]`` is a deadband spring: it pulls when stretched past L_rest and never
pushes, i.e. tension-only.  ``prestrain`` sets L_rest slightly below the fitted length so every
strap starts taut, as a fastened cuff does.
"""
from __future__ import annotations

import mujoco
import numpy as np

from codesign.interfaces import CodesignError, Interface
from codesign.modeltools import fit_weld


class Straps(Interface):
    name = "straps"

    def __init__(self, stiffness: float = 4000.0, damping: float = 5.0, prestrain: float = 0.05, **_):
        if stiffness <= 0 or damping < 0 or not (0 <= prestrain < 0.5):
            raise CodesignError("straps: need stiffness > 0, damping >= 0 and 0 <= prestrain < 0.5")
        self.k, self.b, self.prestrain = float(stiffness), float(damping), float(prestrain)
        self._straps: list[tuple[str, str, str, str, float, float, int]] = []

    def add(self, spec, device_prefix, attachments, human) -> None:
        self._straps = []
        for att in attachments:
            seg_body = spec.body(human.segment_map[att.segment])
            if seg_body is None:
                raise CodesignError(f"straps: human has no segment '{att.segment}' for cuff '{att.name}'")
            for i, site in enumerate(att.sites):
                cuff_site = device_prefix + site
                human_site = f"strap_{att.name}_{i}"
                seg_body.add_site(name=human_site, size=[0.004, 0, 0], rgba=[0.2, 1, 0.2, 1])
                t = spec.add_tendon(name=f"strap_{att.name}_{i}", stiffness=[self.k, 0, 0],
                                    damping=[self.b, 0, 0], springlength=[0.0, 0.01],
                                    rgba=[0.1, 0.8, 0.1, 1], width=0.002)
                t.wrap_site(cuff_site)
                t.wrap_site(human_site)
                self._straps.append((att.name, device_prefix + att.cuff_body, cuff_site, human_site,
                                     att.depth, att.twist, i))

    def fit(self, model, data, ctx) -> None:
        mujoco.mj_kinematics(model, data)
        for name, cuff_body, cuff_site, human_site, depth, twist, i in self._straps:
            b = model.body(cuff_body).id
            centre, axis = data.xpos[b], data.xmat[b].reshape(3, 3)[:, 2]
            p = data.site_xpos[model.site(cuff_site).id]
            radial = (p - centre) - ((p - centre) @ axis) * axis
            radial /= max(np.linalg.norm(radial), 1e-9)
            tangent = np.cross(axis, radial)
            lean = tangent if i % 2 == 0 else axis * (1 if (i // 2) % 2 == 0 else -1)
            anchor = p - depth * radial + depth * np.tan(twist) * lean * (1 if i % 4 < 2 else -1)
            s = model.site(human_site).id
            hb = model.site_bodyid[s]
            model.site_pos[s] = data.xmat[hb].reshape(3, 3).T @ (anchor - data.xpos[hb])
            model.site_sameframe[s] = 0   # compiled at the body origin; MuJoCo would skip site_pos
            t = model.tendon(f"strap_{name}_{i}").id
            model.tendon_lengthspring[t] = [0.0, np.linalg.norm(p - anchor) * (1 - self.prestrain)]
        mujoco.mj_kinematics(model, data)

    def _ids(self, model):
        ids = getattr(self, "_tendon_ids", None)
        if ids is None or len(ids) != len(self._straps):
            ids = np.array([model.tendon(f"strap_{n}_{i}").id for n, *_, i in self._straps], int)
            self._tendon_ids = ids
        return ids

    def tensions(self, model, data) -> np.ndarray:
        """Strap force as MuJoCo applies it: spring beyond the rest length plus damping (N)."""
        ids = self._ids(model)
        length, vel = data.ten_length[ids], data.ten_velocity[ids]
        hi = model.tendon_lengthspring[ids, 1]
        spring = model.tendon_stiffness[ids] * np.maximum(length - hi, 0.0)
        return spring + model.tendon_damping[ids] * vel

    def groups(self) -> list[str]:
        return [s[0] for s in self._straps]

    def cuff_forces(self, model, data) -> dict[str, np.ndarray]:
        """Net force (world, N) the straps of each cuff exert on the device: each tension along its
        strap, from the cuff site towards the anchor on the human (positions from ``data``)."""
        out: dict[str, np.ndarray] = {}
        for (name, _, cuff_site, human_site, *_), tension in zip(self._straps, self.tensions(model, data)):
            d = data.site_xpos[model.site(human_site).id] - data.site_xpos[model.site(cuff_site).id]
            out[name] = out.get(name, np.zeros(3)) + tension * d / max(np.linalg.norm(d), 1e-12)
        return out


class Welds(Interface):
    """Rigid weld per cuff (the idealised coupling most exoskeleton models use, for comparison)."""
    name = "weld"

    def __init__(self, **_):
        self._welds: list[tuple[str, str, str]] = []

    def add(self, spec, device_prefix, attachments, human) -> None:
        self._welds = []
        for att in attachments:
            seg = human.segment_map[att.segment]
            spec.add_equality(name=f"weld_{att.name}", type=mujoco.mjtEq.mjEQ_WELD,
                              objtype=mujoco.mjtObj.mjOBJ_BODY, name1=device_prefix + att.cuff_body, name2=seg,
                              data=[0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 1, 0], solref=[0.005, 1.0])
            self._welds.append((att.name, device_prefix + att.cuff_body, seg))

    def fit(self, model, data, ctx) -> None:
        """Weld at the current relative pose.  MuJoCo's relpose is the pose of body2 (segment) in
        body1's (cuff) frame; the anchor is body2's origin (checked: constraint violation 0)."""
        mujoco.mj_kinematics(model, data)
        for name, b1, b2 in self._welds:
            e = model.equality(f"weld_{name}").id
            fit_weld(model, data, e, model.body(b1).id, model.body(b2).id)

    def tensions(self, model, data) -> np.ndarray:
        """Magnitude of each weld's constraint force (N)."""
        out = np.zeros(len(self._welds))
        if data.nefc == 0:
            return out
        for k, (name, *_) in enumerate(self._welds):
            e = model.equality(f"weld_{name}").id
            rows = np.where((data.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY) & (data.efc_id == e))[0]
            out[k] = np.linalg.norm(data.efc_force[rows[:3]]) if len(rows) else 0.0
        return out

    def groups(self) -> list[str]:
        return [w[0] for w in self._welds]
