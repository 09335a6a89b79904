"""The paper's planner-selection task as a Gymnasium environment.

At every planned sample the agent picks which local-search planner LS-R
chooses the next cell; Ordinary Kriging remaps the field after each
sample. The environment is ipp's Rust ``ipp-env`` (the one ``ipp train``
trains on), so an episode here is step for step the Rust one.

* Observation: a ``Dict`` of ``"planes"``, float32 ``(3, ny, nx)``: the
  kriged mean standardised over the map, the kriging variance over its
  maximum, the robot's cell one-hot; and ``"scalars"``, float32 ``(1,)``:
  the samples so far over the budget (``(2,)`` with ``extra_scalars``: and
  the distance travelled in grid diagonals over the budget).
* Action: ``Discrete(len(actions))``, action ``i`` runs LS-``actions[i]``.
* Reward: ``reward="hallucination"`` (the paper's), ``"improvement"``
  (each step's RMSE reduction over the RMSE after the seeds, minus
  ``lambda`` times its travel in grid diagonals) or ``"final"`` (the same
  total paid at the last step); or a dict of ipp-env's ``RewardConfig``
  fields: ``{"kind": "improvement", "lambda": 0.1, "scale": 10.0}``.
* ``info``: ``rmse`` (the map's RMSE after the step), ``distance`` (cells
  travelled so far), ``field`` (the field's id in the dataset), ``action``,
  ``rmse_actions`` (each action's RMSE where the reward tried it),
  ``episode_seed``.

Seeding: ``reset(seed=s)`` runs the Rust environment's episode ``s``;
``reset()`` draws the episode's seed from ``self.np_random``, so a seeded
reset followed by unseeded ones is a reproducible sequence.

Registered as ``ipp/PlannerSelection-v0`` when this module is imported::

    import gymnasium as gym
    import ipp.env
    env = gym.make("ipp/PlannerSelection-v0", dataset="datasets/intel-lab")
"""

from os import PathLike
from typing import Optional, Sequence, Tuple, Union

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import _ipp
from .datasets import resolve

__all__ = ["PlannerSelectionEnv", "ENV_ID", "register"]

ENV_ID = "ipp/PlannerSelection-v0"


def _count(name: str, value, limit: int = 2**64) -> int:
    """``value`` as an integer in ``[0, limit)``, or a ValueError naming
    ``name`` (an integral float such as ``15.0`` is taken; a bool is not)."""
    if isinstance(value, bool):
        raise ValueError(f"{name} = {value!r}: expected an integer, not a bool")
    try:
        v = int(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r}: expected an integer") from None
    if v != value:
        raise ValueError(f"{name} = {value!r}: expected an integer")
    if v < 0:
        raise ValueError(f"{name} = {v}: expected a non-negative integer")
    if v >= limit:
        bound = "2**64" if limit == 2**64 else str(limit)
        raise ValueError(f"{name} = {v}: expected an integer below {bound}")
    return v


class PlannerSelectionEnv(gym.Env):
    """The planner-selection environment over one split of a dataset.

    ``dataset``: a dataset folder (``datasets/intel-lab`` ships with ipp);
    ``split``: ``"train"`` or ``"test"``; ``split_kind``: ``"random"`` or
    ``"blocked"`` (default: the dataset's); ``actions``: the LS radii R
    (default RL-21's ``(2, 1)``); ``budget``: samples per episode, the
    ``seeds`` (cells ``(x, y)`` sampled first) included; ``belief``: what
    the episodes map with, ``"ordinary"`` (kriging, the default),
    ``{"kind": "drift", "components": P}`` or ``"learned"`` (a Gaussian
    process learned from the split's training fields; a dict may override
    ``psill``, ``range``, ``nugget``, ``shrinkage``), the same keys and
    checks as a TOML config's ``belief``.
    """

    metadata = {"render_modes": []}

    #: Episode seeds are unsigned 64-bit integers: ``0 <= seed < 2**64``.
    SEED_LIMIT = 2**64

    def __init__(
        self,
        dataset: Union[str, PathLike] = "datasets/intel-lab",
        split: str = "train",
        actions: Sequence[float] = (2, 1),
        reward: Union[str, dict] = "hallucination",
        seed: Optional[int] = None,
        split_kind: Optional[str] = None,
        budget: int = 15,
        seeds: Sequence[Tuple[int, int]] = ((1, 1), (2, 2), (3, 3)),
        extra_scalars: bool = False,
        belief: Union[str, dict] = "ordinary",
    ):
        super().__init__()
        if isinstance(belief, str):
            belief = {"kind": belief}
        elif not isinstance(belief, dict):
            raise ValueError(f"belief: expected a kind name or a dict, got {type(belief).__name__}")
        if isinstance(reward, str):
            reward = {"kind": reward}
        elif not isinstance(reward, dict):
            raise ValueError(f"reward: expected a kind name or a dict, got {type(reward).__name__}")
        self._env = _ipp.Env(
            str(resolve(dataset)),
            split,
            split_kind,
            [float(a) for a in actions],
            dict(reward),
            _count("budget", budget),
            [(_count(f"seeds[{i}][0]", x), _count(f"seeds[{i}][1]", y)) for i, (x, y) in enumerate(seeds)],
            bool(extra_scalars),
            dict(belief),
        )
        self.actions = tuple(float(a) for a in actions)
        self.action_space = spaces.Discrete(len(self.actions))
        planes, scalars = self._env.reset(0)
        low = np.zeros(planes.shape, dtype=np.float32)
        high = np.ones(planes.shape, dtype=np.float32)
        # The mean plane is standardised over the map's c cells: no value
        # exceeds sqrt(c - 1) standard deviations.
        bound = float(np.sqrt(planes[0].size - 1))
        low[0], high[0] = -bound, bound
        self.observation_space = spaces.Dict(
            {
                "planes": spaces.Box(low, high, dtype=np.float32),
                "scalars": spaces.Box(0.0, 1.0, scalars.shape, dtype=np.float32),
            }
        )
        self._running = False
        if seed is not None:
            self.reset(seed=seed)

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        if seed is not None:
            seed = _count("seed", seed, self.SEED_LIMIT)
        super().reset(seed=seed)
        if seed is not None:
            episode_seed = seed
        else:
            episode_seed = int(self.np_random.integers(0, 2**63))
        planes, scalars = self._env.reset(episode_seed)
        self._running = True
        self._seed = episode_seed
        return {"planes": planes, "scalars": scalars}, {"episode_seed": episode_seed}

    def step(self, action):
        if not self._running:
            raise RuntimeError("step called with no episode running; call reset first")
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not in {self.action_space}")
        planes, scalars, reward, terminated, info = self._env.step(int(action))
        self._running = not terminated
        info["episode_seed"] = self._seed
        return {"planes": planes, "scalars": scalars}, float(reward), bool(terminated), False, info


def register() -> None:
    """Registers ``ipp/PlannerSelection-v0`` with Gymnasium (done on
    import; calling it again does nothing)."""
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="ipp.env:PlannerSelectionEnv")


register()
