"""Human motor policy by RL: rsl-rl PPO on a MuJoCo musculoskeletal walking environment with
DynSyn-style muscle synergies, and the frozen ``policy`` controller that runs it in the rollout.

* :mod:`codesign.rl.env`: the MDP (:class:`Observer`: observations/reward/termination shared with the
  controller) and :class:`MuscleWalkEnv` (rsl-rl ``VecEnv`` over N in-process MuJoCo copies).
* :mod:`codesign.rl.synergy`: random passive motion -> length-change similarity -> k-medoids groups.
* :mod:`codesign.rl.train`: OnPolicyRunner config, ``train`` (and resume), ``evaluate``.
* :mod:`codesign.rl.policy`: :class:`PolicyController` (role "human", name "policy"), ``FrozenPolicy``.

Heavy imports (torch, rsl_rl) happen inside these modules, not here.
"""
