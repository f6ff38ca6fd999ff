"""A learner's baseline on ``hydrosim/ElbowTracking-v0``: a standard algorithm trained for a stated budget, its
return and RMS tracking error beside SMCSPO's and a random policy's (not a test; not part of ``make test``).

    python benchmarks/baseline_elbow.py [--algo ars] [--budget 1000000] [--out docs/baselines/elbow_tracking.json]
    python benchmarks/baseline_elbow.py --algo ppo --budget 1000000    # where stable-baselines3 (torch) is installed

``ars``: Augmented Random Search (Mania, Guy, Recht 2018, "Simple random search provides a competitive approach
to reinforcement learning", V2-t's scaling without its centring): a linear policy a = clip(M o / sigma, -1, 1)
on each joint's error components [e, e_dot] of the observation (``--features all``: the whole observation,
reference included, which over-fits the short training episodes' stretch of the reference) scaled by their
running standard deviation (``--center``: o - mu, V2's centring, which turns the position gain into a bias),
``--directions`` random directions per iteration, each
evaluated + and - on a pair of worlds of the native vector env (one BatchSession; the pair shares its seed), the
best ``--top`` directions kept; numpy only. ``ppo``: Stable-Baselines3's PPO with its defaults on the SB3
adapter (:mod:`hydrosim.envs.sb3`) with VecNormalize (observations and rewards normalised). Training episodes
are ``--train-duration`` s of the env (the default variations drawn at each reset); the budget counts every
world-step of training. Evaluation: the full 8 s episode, seeds 1000.. (never trained on), for the trained
policy, SMCSPO (the bundled law acting on the observation, ``ref_dd`` = 0 as the observation lacks it) and a
uniform random policy; return and RMS error (rad) per seed, their means.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import hydrosim.envs as envs  # noqa: E402
from controllers.smc import SMCSPO  # noqa: E402

EVAL_SEEDS = tuple(range(1000, 1005))


def evaluate(policy_for, seeds=EVAL_SEEDS) -> dict:
    """Return and RMS error of full episodes; ``policy_for(env)`` gives a policy obs, info -> action."""
    env = gym.make(envs.ELBOW_TRACKING)
    returns, rms = [], []
    for seed in seeds:
        obs, info = env.reset(seed=seed)
        policy = policy_for(env)
        total, sq, n, done = 0.0, 0.0, 0, False
        while not done:
            obs, r, term, trunc, info = env.step(policy(obs, info))
            total, sq, n, done = total + r, sq + float(np.sum(info["error"] ** 2)), n + 1, term or trunc
        returns.append(total)
        rms.append(float(np.sqrt(sq / n)))
    env.close()
    return {"return_mean": float(np.mean(returns)), "rms_error_rad_mean": float(np.mean(rms)),
            "returns": [round(x, 4) for x in returns], "rms_error_rad": [round(x, 6) for x in rms]}


def smcspo_for(env):
    sc = env.get_wrapper_attr("scenario")
    joint = sc.replace({}, {"elbow": "smcspo"}).joint("elbow")
    law = SMCSPO(joint.gains, joint.control_dt)
    law.reset(0.0, joint.initial_q, joint.initial_qd)
    scale = env.get_wrapper_attr("action_scale")[0]

    def act(obs, info):
        e, e_dot, ref, ref_d = obs
        u = law.update(info["t"], e + ref, ref, ref_d, 0.0, e_dot + ref_d)
        return np.array([np.clip(u / scale, -1.0, 1.0)], dtype=np.float32)
    return act


def random_for(seed: int):
    rng = np.random.default_rng(seed)
    return lambda env: (lambda obs, info: rng.uniform(-1, 1, 1).astype(np.float32))


class RunningStat:
    """Mean and standard deviation of the observations seen (Welford), per component."""

    def __init__(self, n: int):
        self.count, self.mean, self.m2 = 0, np.zeros(n), np.zeros(n)

    def push(self, x: np.ndarray) -> None:
        for row in np.atleast_2d(x):
            self.count += 1
            d = row - self.mean
            self.mean += d / self.count
            self.m2 += d * (row - self.mean)

    @property
    def std(self) -> np.ndarray:
        return np.sqrt(self.m2 / max(self.count - 1, 1)) + 1e-8


def train_ars(budget: int, train_duration: float, directions: int, top: int, step_size: float, noise: float,
              seed: int, features: str, center: bool) -> tuple[dict, dict]:
    rng = np.random.default_rng(seed)
    worlds = 2 * directions
    venv = gym.make_vec(envs.ELBOW_TRACKING, worlds, vectorization_mode="vector_entry_point",
                        overrides={"duration": train_duration})
    n_act = venv.single_action_space.shape[0]
    cols = np.arange(4 * n_act) if features == "all" else np.flatnonzero(np.arange(4 * n_act) % 4 < 2)
    n_obs = len(cols)
    theta = np.zeros((n_act, n_obs))
    stat = RunningStat(n_obs)
    stat.push(np.zeros(n_obs))
    used, it, history = 0, 0, []
    while used < budget:
        deltas = rng.standard_normal((directions, n_act, n_obs))
        thetas = np.concatenate([theta + noise * deltas, theta - noise * deltas])
        ep_seeds = rng.integers(0, 2**31 - 1, directions)
        obs, _ = venv.reset(seed=[int(s) for s in np.concatenate([ep_seeds, ep_seeds])])
        obs = obs[:, cols]
        mu, sd = (stat.mean.copy() if center else np.zeros(n_obs)), stat.std.copy()  # fixed during the rollouts
        totals, done = np.zeros(worlds), np.zeros(worlds, dtype=bool)
        while not done.all():
            stat.push(obs[~done])
            z = (obs - mu) / sd
            acts = np.clip(np.einsum("wao,wo->wa", thetas, z), -1.0, 1.0).astype(np.float32)
            obs, r, term, trunc, _ = venv.step(acts)
            obs = obs[:, cols]
            totals += np.where(done, 0.0, r)
            used += int(np.sum(~done))
            done |= term | trunc
        plus, minus = totals[:directions], totals[directions:]
        best = np.argsort(-np.maximum(plus, minus))[:top]
        sigma_r = np.std(np.concatenate([plus[best], minus[best]])) + 1e-12
        theta = theta + step_size / (top * sigma_r) * np.einsum("k,kao->ao", plus[best] - minus[best], deltas[best])
        it += 1
        history.append(round(float(np.mean(totals)), 4))
    venv.close()
    mu, sd = (stat.mean.copy() if center else np.zeros(n_obs)), stat.std.copy()

    def policy_for(env):
        return lambda obs, info: np.clip(theta @ ((obs[cols] - mu) / sd), -1.0, 1.0).astype(np.float32)

    return {"features": [int(c) for c in cols], "iterations": it, "world_steps": used,
            "mean_train_return_per_iteration": history,
            "theta": theta.tolist(), "obs_mean": mu.tolist(), "obs_std": sd.tolist()}, evaluate(policy_for)


def train_ppo(budget: int, train_duration: float, seed: int) -> tuple[dict, dict]:
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from hydrosim.envs.sb3 import as_vec_env

    venv = VecNormalize(as_vec_env(8, overrides={"duration": train_duration}))
    model = PPO("MlpPolicy", venv, seed=seed, verbose=0)
    model.learn(total_timesteps=budget)
    venv.training = False

    def policy_for(env):
        return lambda obs, info: model.predict(venv.normalize_obs(obs[None]), deterministic=True)[0][0]

    return {"world_steps": budget, "vec_normalize": True}, evaluate(policy_for)


def table(res: dict) -> list[str]:
    """The markdown rows docs/envs.md quotes (tests/test_envs.py checks they are there)."""
    rows = ["| policy | return (mean of 5 seeds) | RMS error, rad |", "|---|---:|---:|"]
    for name in ("trained", "smcspo", "random"):
        r = res[name]
        label = f"{res['algo'].upper()}, {res['training']['world_steps']:,} world-steps" if name == "trained" else name
        rows.append(f"| {label} | {r['return_mean']:.2f} | {r['rms_error_rad_mean']:.4f} |")
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--algo", choices=("ars", "ppo"), default="ars")
    p.add_argument("--budget", type=int, default=1_000_000, help="training world-steps")
    p.add_argument("--train-duration", type=float, default=2.0, help="s, a training episode")
    p.add_argument("--directions", type=int, default=8)
    p.add_argument("--top", type=int, default=4)
    p.add_argument("--step-size", type=float, default=0.1)
    p.add_argument("--noise", type=float, default=0.1)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--features", choices=("errors", "all"), default="errors",
                   help="ars: the policy's inputs, each joint's [e, e_dot] or the whole observation")
    p.add_argument("--center", action="store_true", help="ars: subtract the running mean too (V2's centring)")
    p.add_argument("--out")
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    if args.algo == "ars":
        training, trained = train_ars(args.budget, args.train_duration, args.directions, args.top,
                                      args.step_size, args.noise, args.seed, args.features,
                                      args.center)
    else:
        training, trained = train_ppo(args.budget, args.train_duration, args.seed)
    res = {"env": envs.ELBOW_TRACKING, "algo": args.algo, "args": vars(args), "training": training,
           "train_wall_s": round(time.perf_counter() - t0, 1), "load_avg_1m": round(os.getloadavg()[0], 2),
           "eval_seeds": list(EVAL_SEEDS), "trained": trained, "smcspo": evaluate(smcspo_for),
           "random": evaluate(random_for(args.seed))}
    print("\n".join(table(res)))
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(res, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
