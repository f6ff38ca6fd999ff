"""Two policies on the hydraulic elbow environment, headless: random actions, and the bundled SMCSPO law
acting through the environment's observation (it needs y and the reference, which the observation holds).
Prints each one's return over an episode. Nothing is trained.

    python scenarios/gym_policies.py [--duration 4] [--seed 0]
"""

from __future__ import annotations

import argparse

import numpy as np

import hydrosim
import hydrosim.envs as envs
from controllers.smc import SMCSPO


def episode(env, policy, seed: int) -> tuple[float, int, str]:
    obs, info = env.reset(seed=seed)
    total, steps, done = 0.0, 0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(obs, info))
        total, steps, done = total + reward, steps + 1, terminated or truncated
    return total, steps, info["status"]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=4.0)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    env = envs.HydrosimEnv("elbow_hydraulic_sine", ["elbow"], overrides={"duration": args.duration})
    rng = np.random.default_rng(args.seed)
    print(f"random:  return {episode(env, lambda o, i: rng.uniform(-1, 1, 1).astype(np.float32), args.seed)}")

    joint = hydrosim.load("elbow_hydraulic_sine", {"duration": args.duration}, {"elbow": "smcspo"}).joint("elbow")
    law = SMCSPO(joint.gains, joint.control_dt)
    law.reset(0.0, joint.initial_q, joint.initial_qd)

    def smcspo(obs, info):
        e, e_dot, ref, ref_d = obs
        u = law.update(info["t"], e + ref, ref, ref_d, 0.0, e_dot + ref_d)  # ref_dd: not observed (0)
        return np.array([u / env.action_scale[0]], dtype=np.float32)

    print(f"smcspo:  return {episode(env, smcspo, args.seed)}")
    env.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
