"""Human motor policy by RL: rsl-rl PPO on a MuJoCo musculoskeletal walking environment with
DynSyn-style muscle synergies.  The frozen ``policy`` controller that runs a trained policy in the
rollout is a plugin (``codesign_policy``).

* :mod:`codesign.rl.env`: the MDP (:class:`Observer`: observations/reward/termination shared with the
  controller) and :class:`MuscleWalkEnv` (rsl-rl ``VecEnv`` over N in-process MuJoCo copies).
* :mod:`codesign.rl.synergy`: random passive motion -> length-change similarity -> k-medoids groups.
* :mod:`codesign.rl.train`: OnPolicyRunner config, ``train`` (and resume), ``evaluate``.

Heavy imports (torch, rsl_rl) happen inside these modules, not here.
"""
