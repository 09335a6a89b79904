"""Trains Stable-Baselines3's DQN on ipp's planner-selection environment for
a few hundred steps: a smoke test of the Gymnasium interface with an
off-the-shelf learner, not a result (the paper's policies take 100K steps;
`ipp train` trains them in Rust).

    python3 -m venv v && v/bin/pip install "./crates/python[env]" stable-baselines3
    v/bin/python crates/python/examples/sb3_dqn.py --steps 500

torch is heavy, so this is not run in CI.
"""

import argparse

import gymnasium as gym
import numpy as np

import ipp.env  # noqa: F401  (registers ipp/PlannerSelection-v0)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dataset", default="datasets/intel-lab")
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    from stable_baselines3 import DQN

    env = gym.make("ipp/PlannerSelection-v0", dataset=args.dataset, actions=(2, 1),
                   reward={"kind": "improvement", "lambda": 0.0, "scale": 10.0})
    model = DQN("MultiInputPolicy", env, learning_starts=100, buffer_size=10_000,
                train_freq=4, seed=args.seed, verbose=0)
    model.learn(total_timesteps=args.steps)

    test = gym.make("ipp/PlannerSelection-v0", dataset=args.dataset, split="test", actions=(2, 1))
    finals, dists = [], []
    for episode in range(10):
        obs, _ = test.reset(seed=1000 + episode)
        done = False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, _, done, _, info = test.step(int(action))
        finals.append(info["rmse"])
        dists.append(info["distance"])
    print(f"{args.steps} steps: test final RMSE {np.mean(finals):.3f}, distance {np.mean(dists):.1f} (10 episodes)")


if __name__ == "__main__":
    main()
