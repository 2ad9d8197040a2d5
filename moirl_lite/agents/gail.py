"""GAIL (Ho & Ermon 2016): a discriminator tells expert pairs from the policy's; the policy learns from it.

The paper's Table 5 baseline, one learner per preference (Chapter 6). The discriminator is ours; the
generator is Stable-Baselines3's PPO, a maintained on-policy learner that does not update per environment
step, which is what makes GAIL affordable on a CPU. GAIL's saddle point (Ho & Ermon 2016, Eq. 16):

    min_π max_D  E_πE[log D(s, a)] + E_π[log(1 − D(s, a))] − λ H(π),

with D(s, a) the probability that (s, a) is an expert's. The policy is trained by PPO on the reward
r(s, a) = −log(1 − D(s, a)) = softplus(logit D), positive and largest on pairs D takes for the expert's.
A :class:`DiscriminatorReward` wrapper puts that reward on the environment's steps, so PPO is used unchanged.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ..nets import mlp


#: The least spread :class:`PairNet` divides by. A dimension the experts barely vary (a standing robot's
#: joints: 0.001) would otherwise be magnified a thousandfold, and D would tell the policy apart by it alone.
MIN_STD = 0.1


class PairNet(nn.Module):
    """An MLP on state-action pairs standardized by the expert pairs' mean and spread (at least
    :data:`MIN_STD`), so one learning rate serves every task: GAIL's discriminator and InfoGAIL's posterior."""

    def __init__(self, obs_dim: int, act_dim: int, n_out: int, hidden=(100, 100), mean=None, std=None):
        super().__init__()
        dim = obs_dim + act_dim
        self.net = mlp(dim, n_out, tuple(hidden))
        std = torch.ones(dim) if std is None else torch.as_tensor(std).float().clamp(min=MIN_STD)
        self.register_buffer("mean", torch.zeros(dim) if mean is None else torch.as_tensor(mean).float())
        self.register_buffer("std", std)

    def forward(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        return self.net((torch.cat([obs, act], -1) - self.mean) / self.std)


class Discriminator(PairNet):
    """logit D(s, a): the log-odds that the pair is an expert's."""

    def __init__(self, obs_dim: int, act_dim: int, hidden=(100, 100), mean=None, std=None):
        super().__init__(obs_dim, act_dim, 1, hidden, mean, std)

    def forward(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        return super().forward(obs, act).squeeze(-1)

    def reward(self, obs: np.ndarray, act: np.ndarray, kind: str = "positive") -> np.ndarray:
        """The policy's reward for a batch of pairs (numpy in, numpy out): ``"positive"``, Ho & Ermon's
        −log(1 − D) = softplus(logit), or ``"logit"``, log D − log(1 − D).

        The positive form pays every step, so on a task whose episodes end (DST's treasures, a robot's fall)
        a policy gains by never ending them: the termination bias of Chapter 4. The logit form is negative
        on pairs D takes for the policy's, so ending early is not free of charge either way."""
        with torch.inference_mode():
            logit = self(torch.as_tensor(obs, dtype=torch.float32), torch.as_tensor(act, dtype=torch.float32))
        return (F.softplus(logit) if kind == "positive" else logit).numpy()


def discriminator_loss(disc: Discriminator, expert: tuple[torch.Tensor, torch.Tensor],
                       policy: tuple[torch.Tensor, torch.Tensor]) -> tuple[torch.Tensor, dict]:
    """The negated inner objective of Eq. 16 as a binary cross-entropy: expert pairs labelled 1, policy's 0.
    Returns the loss and its accuracy on both sets (0.5: D cannot tell them apart)."""
    e, p = disc(*expert), disc(*policy)
    loss = F.binary_cross_entropy_with_logits(e, torch.ones_like(e)) + \
        F.binary_cross_entropy_with_logits(p, torch.zeros_like(p))
    accuracy = 0.5 * ((e > 0).float().mean() + (p < 0).float().mean())
    return loss, {"disc_loss": loss.item(), "disc_accuracy": accuracy.item()}


@dataclass
class GAILConfig:
    """Settings of :func:`train_gail`; the defaults are the paper's Appendix Table 11 where it gives them
    (hidden [100, 100], discriminator lr 0.005 — ours is Adam's 3e-4, see ``disc_lr``), PPO's otherwise."""

    steps: int = 100_000  # environment steps
    rollout: int = 2048  # PPO's steps per update (n_steps): one discriminator phase per rollout
    disc_lr: float = 3e-4
    posterior_lr: float = 0.01  # InfoGAIL's Q(c | s, a): the paper's encoder learning rate (Table 12)
    disc_epochs: int = 5  # passes over each rollout by the discriminator
    disc_batch: int = 256
    hidden: tuple = (100, 100)
    policy_lr: float = 3e-4
    ent_coef: float = 0.0
    gamma: float = 0.99
    reward: str = "positive"  # Ho & Ermon's −log(1 − D); "logit": log D − log(1 − D)
    info_weight: float = 1.0  # InfoGAIL's λ₁ on log Q(c | s, a) (the paper's Table 12)
    info_reward: str = "log_q"  # λ₁ log Q(c|s,a) (≤ 0), or "mi": λ₁ (log Q(c|s,a) + log n), H(c) added per step
    label_weight: float = 4.0  # Ess-InfoGAIL: Q's cross-entropy on the annotated demonstrations (our reading of λ₂)
    entropy_weight: float = 3.0  # Ess-InfoGAIL: Q's mean entropy on the expert pairs (our reading of λ₃)
    absorbing: bool = True  # episodes run to the time limit through an absorbing state (DAC)
    obs_norm: str = "none"  # "demos": PPO reads (s − mean)/std of the experts' live states (standardized_inputs)
    time_limit: int = 100
    seed: int = 0
    eval_every: int = 8192  # environment steps between periodic evaluations (at the end of a rollout)
    eval_episodes: int = 3
    checkpoint_every: int = 16384

    def __post_init__(self):
        self.hidden = tuple(self.hidden)
        for name in ("steps", "rollout", "disc_epochs", "disc_batch", "time_limit", "eval_every", "eval_episodes",
                     "checkpoint_every"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"GAILConfig {name}={value!r}: must be a whole number of at least 1.")
        if self.reward not in ("positive", "logit"):
            raise ValueError(f"GAILConfig reward={self.reward!r}: use 'positive' or 'logit'.")
        if self.info_reward not in ("log_q", "mi"):
            raise ValueError(f"GAILConfig info_reward={self.info_reward!r}: use 'log_q' or 'mi'.")
        if self.obs_norm not in ("none", "demos"):
            raise ValueError(f"GAILConfig obs_norm={self.obs_norm!r}: use 'none' or 'demos'.")

    @classmethod
    def from_dict(cls, values: dict, source: str = "the configuration") -> GAILConfig:
        """From plain values (a JSON file's), refusing keys it does not know."""
        from ..train_config import refuse_unknown

        refuse_unknown(values, cls, source)
        return cls(**values)

    def to_dict(self) -> dict:
        from dataclasses import asdict

        return {**asdict(self), "hidden": list(self.hidden)}


def clip_actions(actions: np.ndarray, space) -> np.ndarray:
    """The actions the environment executed: PPO stores its Gaussian samples unclipped."""
    return np.clip(actions, space.low, space.high)


def absorbed(task_obs: np.ndarray) -> np.ndarray:
    """Which rows of observations with :class:`AbsorbingState`'s last flag are absorbed."""
    return task_obs[:, -1] > 0.5


def as_judged(task_obs: np.ndarray, actions: np.ndarray, absorbing: bool) -> np.ndarray:
    """The actions D and Q see: zeros where absorbed, as in the expert's padded pairs (:func:`expert_pairs`)."""
    actions = np.array(actions, dtype=np.float32)
    if absorbing:
        actions[absorbed(task_obs)] = 0.0
    return actions


class DiscriminatorReward:
    """A Stable-Baselines3 ``VecEnv`` wrapper whose step reward is the discriminator's, r(s, a) with s the
    observation the action was chosen on. The environment's own vector reward stays in ``info`` (our
    :class:`~moirl_lite.envs.PreferenceEnv` puts it there): episodes are still scored by the true return."""

    def __new__(cls, venv, disc: Discriminator, kind: str = "positive", absorbing: bool = False,
                task_dim: int | None = None, bonus=None):
        from stable_baselines3.common.vec_env import VecEnvWrapper

        class _Wrapper(VecEnvWrapper):
            def reset(self):
                self.last_obs = self.venv.reset()
                return self.last_obs

            def step_async(self, actions):
                self.actions = np.asarray(actions)
                self.venv.step_async(actions)

            def step_wait(self):
                obs, _, dones, infos = self.venv.step_wait()
                task = self.last_obs[:, :task_dim]  # InfoGAIL's code is not for D
                actions = as_judged(task, self.actions, absorbing)
                reward = disc.reward(task, actions, kind)
                if bonus is not None:  # InfoGAIL: λ₁ log Q(c | s, a)
                    reward = reward + bonus(self.last_obs, actions)
                reward = reward.astype(np.float32)
                self.last_obs = obs  # after an automatic reset: the new episode's first observation
                for info in infos:  # SB3 reads "episode" as its Monitor's record; ours keeps its own name
                    if "episode" in info:
                        info["vector_episode"] = info.pop("episode")
                return obs, reward, dones, infos

        return _Wrapper(venv)


class AbsorbingState:
    """A Gymnasium wrapper that does not end an episode where the task does: it moves to an absorbing state
    and stays there until the time limit (Kostrikov et al. 2019, "Discriminator-Actor-Critic").

    Observations gain a last coordinate, 1 in the absorbing state (where the others are 0) and 0 elsewhere.
    The discriminator then judges *when* an episode ends, as it judges every other step: the expert's
    demonstrations spend their remaining steps absorbed (:func:`expert_pairs`), so neither ending early nor
    never ending is free (Chapter 4's termination bias, here for GAIL). Actions taken while absorbed do
    not matter and are seen as zeros."""

    def __new__(cls, env, time_limit: int):
        import gymnasium as gym

        class _Absorbing(gym.Wrapper):
            def __init__(self, env):
                super().__init__(env)
                low, high = env.observation_space.low, env.observation_space.high
                self.observation_space = gym.spaces.Box(np.append(low, 0.0).astype(np.float32),
                                                        np.append(high, 1.0).astype(np.float32))
                self.absorbed, self.t = False, 0

            def reset(self, **kwargs):
                obs, info = self.env.reset(**kwargs)
                self.absorbed, self.t = False, 0
                return np.append(obs, 0.0).astype(np.float32), info

            def step(self, action):
                self.t += 1
                if self.absorbed:
                    obs, info = absorbing_obs(self.observation_space.shape[0]), {"vector_reward": None}
                    return obs, 0.0, False, self.t >= time_limit, info
                obs, reward, terminated, truncated, info = self.env.step(action)
                if terminated and self.t < time_limit:
                    self.absorbed = True  # the episode's record (info["episode"]) is already complete
                    return np.append(obs, 0.0).astype(np.float32), reward, False, False, info
                ended = truncated or terminated or self.t >= time_limit  # a limit shorter than the task's cuts too
                return np.append(obs, 0.0).astype(np.float32), reward, False, ended, info

        return _Absorbing(env)


def absorbing_obs(dim: int) -> np.ndarray:
    obs = np.zeros(dim, dtype=np.float32)
    obs[-1] = 1.0
    return obs


class LatentCode:
    """InfoGAIL's latent code (Li et al. 2017): a Gymnasium wrapper that draws c uniformly from ``n`` values
    at every reset and appends its one-hot vector to the observations, so the policy is π(a | s, c)."""

    def __new__(cls, env, n: int, seed: int = 0):
        import gymnasium as gym

        class _Code(gym.ObservationWrapper):
            def __init__(self, env):
                super().__init__(env)
                box = env.observation_space
                self.observation_space = gym.spaces.Box(np.append(box.low, np.zeros(n)).astype(np.float32),
                                                        np.append(box.high, np.ones(n)).astype(np.float32))
                self.rng, self.code = np.random.default_rng(seed), 0

            def reset(self, **kwargs):
                self.code = int(self.rng.integers(n))
                return super().reset(**kwargs)

            def observation(self, obs):
                return np.append(obs, np.eye(n, dtype=np.float32)[self.code]).astype(np.float32)

        return _Code(env)


class Posterior(PairNet):
    """InfoGAIL's Q(c | s, a): logits over the codes, from one state-action pair."""

    def __init__(self, obs_dim: int, act_dim: int, n_codes: int, hidden=(100, 100), mean=None, std=None):
        super().__init__(obs_dim, act_dim, n_codes, hidden, mean, std)


def standardized_inputs(mean, std):
    """Stable-Baselines3 ``policy_kwargs`` that make PPO's networks read (s − mean) / std: SB3's PPO, unlike
    the usual MuJoCo settings (VecNormalize), does not normalize its inputs, and a robot's velocities are
    tens of times its joint angles. The map is fixed (the demonstrations', as for D and Q) and lives in the
    policy's weights, so evaluation, checkpoints and resumed runs all see it."""
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

    class Standardize(BaseFeaturesExtractor):
        def __init__(self, observation_space, mean, std):
            super().__init__(observation_space, int(np.prod(observation_space.shape)))
            self.register_buffer("mean", torch.as_tensor(mean, dtype=torch.float32))
            self.register_buffer("std", torch.as_tensor(std, dtype=torch.float32))

        def forward(self, obs: torch.Tensor) -> torch.Tensor:
            return (obs - self.mean) / self.std

    return {"features_extractor_class": Standardize,
            "features_extractor_kwargs": {"mean": list(map(float, mean)), "std": list(map(float, std))}}


def expert_pairs(demos, preference, time_limit: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The (s, a) pairs of the demonstrations of one preference (GAIL learns one preference per learner).

    With ``time_limit`` the observations gain :class:`AbsorbingState`'s flag, and each demonstration that
    ended at a treasure or a fall is followed by absorbing pairs up to the time limit."""
    mine = np.all(np.isclose(demos.preference, preference), axis=1)
    if not mine.any():
        raise ValueError(f"No demonstrations for preference {np.asarray(preference).tolist()}.")
    episode = demos.episode_index()
    rows = mine[episode]
    obs, act = demos.obs[rows].astype(np.float32), demos.act[rows].astype(np.float32)
    if time_limit is None:
        return obs, act
    ends = [e for e in np.flatnonzero(mine) if demos.terminated[episode == e].any()]
    n_abs = int(sum(time_limit - demos.lengths[e] for e in ends))
    obs = np.concatenate([np.hstack([obs, np.zeros((len(obs), 1), np.float32)]),
                          np.tile(absorbing_obs(obs.shape[1] + 1), (n_abs, 1))])
    return obs, np.concatenate([act, np.zeros((n_abs, act.shape[1]), np.float32)])


def train_gail(env_id: str, preference, demos, config: GAILConfig = GAILConfig(), callback=None, resume=None):
    """GAIL for one preference (Ho & Ermon 2016, Algorithm 1, with PPO for the policy step): alternate one PPO
    rollout and update on the discriminator's reward with ``disc_epochs`` passes of the discriminator over
    that rollout against as many expert pairs. ``callback(step, ppo, disc, info, snapshot)`` runs after each
    round (evaluation, checkpoints); ``snapshot()`` is the state that ``resume=`` continues from. Returns the
    PPO model and the discriminator."""
    e_obs, e_act = expert_pairs(demos, preference, config.time_limit if config.absorbing else None)
    ppo, disc, _ = _adversarial(env_id, preference, e_obs, e_act, config, callback=callback, resume=resume)
    return ppo, disc


def train_infogail(env_id: str, preferences, demos, config: GAILConfig = GAILConfig(),
                   info_weight: float = 1.0, callback=None, resume=None, labelled=None):
    """InfoGAIL (Li et al. 2017): GAIL on every preference's demonstrations at once, unlabelled, with a latent
    code c of one value per preference (:class:`LatentCode`) and a posterior Q(c | s, a) (:class:`Posterior`).
    The policy's reward adds λ₁ log Q(c | s, a), the variational lower bound of the mutual information
    I(c; s, a) (their Eq. 4; λ₁ = ``info_weight``, 1 in the paper's Table 12), and Q is trained by
    cross-entropy on the policy's own pairs, whose codes are known; absorbed steps, alike under every code,
    are left out of both. Returns PPO, the discriminator and Q.

    Use ``config.reward="logit"``, log D − log(1 − D). Li et al. train a Wasserstein critic, whose output is a
    signed reward; the logit is the signed reward of our cross-entropy discriminator. The always-positive
    −log(1 − D) rewards a pair the policy already over-produces, so once both codes go one way nothing pushes
    either code to the other expert. Measured on ``tests/two_ways.py`` (two noisy experts that leave the start
    in opposite directions, 16 k steps): with "positive", 3 of 4 runs (seeds 0 and 1, rollouts of 1 000 and
    1 024, one with an entropy bonus of 0.01) put both codes on one expert, apart only by speed (NMI 0), the
    collapse of the paper's Figure 1c; with "logit" and rollouts of 1 000, 4 of 4 runs (seeds 0 to 3) gave each
    expert its own code (NMI 1.0; seed 0 is a test). At 8 k steps seed 1 had not yet separated. Before
    :data:`MIN_STD`, with "positive", both DST codes ended on the 0.7 treasure. Q's learning rate is the paper's
    0.01. With ``config.info_reward="mi"`` the bonus is λ₁(log Q(c | s, a) + log n), the bound's H(c) spread over
    the steps: zero while Q cannot tell the codes apart, where λ₁ log Q alone makes every live step cost λ₁ log n
    and an absorbed one nothing, so the shortest path is cheapest (Chapter 5 measures both on continuous DST).
    ``callback`` and ``resume`` are :func:`train_gail`'s; ``train --algo infogail`` runs it by the learners'
    protocol (:func:`moirl_lite.experiment.learn_infogail`); ``labelled`` makes it :func:`train_ess_infogail`.
    """
    limit = config.time_limit if config.absorbing else None
    pairs = [expert_pairs(demos, w, limit) for w in np.atleast_2d(preferences)]
    e_obs, e_act = (np.concatenate([p[k] for p in pairs]) for k in (0, 1))
    return _adversarial(env_id, np.atleast_2d(preferences)[0], e_obs, e_act, config, len(pairs), info_weight,
                        callback, resume, labelled)


def train_ess_infogail(env_id: str, preferences, demos, config: GAILConfig = GAILConfig(), callback=None,
                       resume=None):
    """Ess-InfoGAIL (Fu et al. 2023): InfoGAIL whose posterior Q(c | s, a) is also taught by the few annotated
    demonstrations, so code j stands for ``preferences[j]`` and no one has to match codes afterwards. Q's loss
    adds, to InfoGAIL's cross-entropy on the policy's pairs, ``config.label_weight`` times the cross-entropy of
    the annotated demonstrations' pairs against their labels (the semi-supervised term) and
    ``config.entropy_weight`` times the mean entropy of Q on all expert pairs, labelled or not (the
    regularized-information-maximization term, which asks Q to be sure of each unlabelled pair). The policy's
    reward is InfoGAIL's, with λ₁ = ``config.info_weight``. Choices ours where the paper leaves them: codes are
    drawn uniformly (Fu et al. estimate the code prior, for imbalanced data; our regimes but one are balanced),
    one-hot (their Gumbel-softmax at τ = 0.1 is nearly that), and without their continuous skill variable.
    ``demos`` must have at least one annotated trajectory per preference (``annotation.apply_regime``)."""
    labelled = labelled_pairs(demos, np.atleast_2d(preferences), config.time_limit if config.absorbing else None)
    return train_infogail(env_id, preferences, demos, config, config.info_weight, callback, resume, labelled)


def labelled_pairs(demos, preferences, time_limit: int | None = None):
    """The annotated demonstrations' (s, a) pairs and the index of each one's label among ``preferences``
    (absorbing pairs left out: they look alike under every code). Raises ``ValueError`` if a preference has
    no annotated trajectory."""
    import dataclasses

    obs, act, code = [], [], []
    for j, w in enumerate(preferences):
        mine = demos.annotated & np.all(np.isclose(demos.label, w), axis=1)
        if not mine.any():
            raise ValueError(f"No annotated demonstration is labelled {np.asarray(w).tolist()}.")
        chosen = demos.select(np.flatnonzero(mine))
        o, a = expert_pairs(dataclasses.replace(chosen, preference=chosen.label), w, time_limit)
        live = ~absorbed(o) if time_limit else np.ones(len(o), bool)
        obs.append(o[live]), act.append(a[live]), code.append(np.full(int(live.sum()), j))
    return np.concatenate(obs), np.concatenate(act), np.concatenate(code)


def _adversarial(env_id, preference, e_obs, e_act, config: GAILConfig, n_codes: int = 0,
                 info_weight: float = 0.0, callback=None, resume=None, labelled=None):
    """The loop GAIL and InfoGAIL share: PPO rollouts on D's reward (+ λ₁ log Q with codes), then D and Q.
    ``labelled`` (obs, act, code) makes it Ess-InfoGAIL: Q also learns those labels and to be sure of expert pairs."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    from ..envs import PreferenceEnv, make_env

    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    task_dim, act_dim = e_obs.shape[1], e_act.shape[1]
    pairs = np.concatenate([e_obs, e_act], 1)
    scale = pairs.mean(0), pairs.std(0) + 1e-3
    disc = Discriminator(task_dim, act_dim, config.hidden, *scale)
    optimizer = torch.optim.Adam(disc.parameters(), lr=config.disc_lr)
    posterior = Posterior(task_dim, act_dim, n_codes, config.hidden, *scale) if n_codes else None
    q_optimizer = torch.optim.Adam(posterior.parameters(), lr=config.posterior_lr) if n_codes else None

    def make():
        env = PreferenceEnv(make_env(env_id), preference)
        env = AbsorbingState(env, config.time_limit) if config.absorbing else env
        return LatentCode(env, n_codes, config.seed) if n_codes else env

    def information(obs, act):  # λ₁ log Q(c | s, a) for a batch of observations that end in c's one-hot
        with torch.inference_mode():
            logits = posterior(torch.as_tensor(obs[:, :task_dim]), torch.as_tensor(act, dtype=torch.float32))
        code = obs[:, task_dim:].argmax(1)
        log_q = torch.log_softmax(logits, -1)[torch.arange(len(code)), code].numpy()
        bonus = info_weight * (log_q + (np.log(n_codes) if config.info_reward == "mi" else 0.0))
        if config.absorbing:  # an absorbed step looks the same under every code: nothing to tell apart
            bonus[absorbed(obs[:, :task_dim])] = 0.0
        return bonus

    venv = DummyVecEnv([make])
    venv.seed(config.seed)
    rewards = DiscriminatorReward(venv, disc, config.reward, config.absorbing, task_dim,
                                  information if n_codes else None)
    policy_kwargs = {"net_arch": list(config.hidden)}
    if config.obs_norm == "demos":  # the experts' live states; the absorbing flag and the code pass through
        own, live = task_dim - int(config.absorbing), e_obs[~absorbed(e_obs)] if config.absorbing else e_obs
        pad = task_dim - own + n_codes
        mean, std = live[:, :own].mean(0), np.maximum(live[:, :own].std(0), MIN_STD)
        policy_kwargs.update(standardized_inputs(np.r_[mean, np.zeros(pad)], np.r_[std, np.ones(pad)]))
    ppo = PPO("MlpPolicy", rewards, n_steps=config.rollout, learning_rate=config.policy_lr,
              ent_coef=config.ent_coef, gamma=config.gamma, seed=config.seed, verbose=0,
              policy_kwargs=policy_kwargs, device="cpu")
    learners = {"policy": ppo.policy, "policy_opt": ppo.policy.optimizer, "disc": disc, "disc_opt": optimizer}
    if n_codes:
        learners.update(posterior=posterior, posterior_opt=q_optimizer)

    def snapshot() -> dict:  # everything a resumed run needs but the environments' state (SB3 keeps that)
        return {"step": ppo.num_timesteps, "torch_rng": torch.get_rng_state(), "numpy_rng": rng.bit_generator.state,
                **{k: copy.deepcopy(v.state_dict()) for k, v in learners.items()}}

    if resume is not None:
        for k, v in learners.items():
            v.load_state_dict(resume[k])
        torch.set_rng_state(resume["torch_rng"])
        rng.bit_generator.state = resume["numpy_rng"]
        ppo.num_timesteps = int(resume["step"])
    while ppo.num_timesteps < config.steps:
        ppo.learn(total_timesteps=config.rollout, reset_num_timesteps=False, log_interval=None)
        buffer = ppo.rollout_buffer
        obs = buffer.observations.reshape(-1, ppo.observation_space.shape[0]).astype(np.float32)
        p_obs = obs[:, :task_dim]
        codes = obs[:, task_dim:].argmax(1) if n_codes else None
        p_act = as_judged(p_obs, clip_actions(buffer.actions.reshape(-1, act_dim), venv.action_space),
                          config.absorbing)
        info = {}
        for _ in range(config.disc_epochs):
            for idx in np.array_split(rng.permutation(len(p_obs)), max(1, len(p_obs) // config.disc_batch)):
                e = rng.integers(len(e_obs), size=len(idx))
                policy_pairs = (torch.as_tensor(p_obs[idx]), torch.as_tensor(p_act[idx]))
                loss, info = discriminator_loss(disc, (torch.as_tensor(e_obs[e]), torch.as_tensor(e_act[e])),
                                                policy_pairs)
                optimizer.zero_grad()
                loss.backward()
                optimizer.step()
                live = idx[~absorbed(p_obs[idx])] if config.absorbing else idx
                if n_codes and len(live):
                    live_pairs = (torch.as_tensor(p_obs[live]), torch.as_tensor(p_act[live]))
                    q_loss = F.cross_entropy(posterior(*live_pairs), torch.as_tensor(codes[live]))
                    if labelled is not None:
                        q_loss = q_loss + semi_supervised_loss(posterior, labelled, e_obs[e], e_act[e], rng,
                                                               config, len(idx))
                    q_optimizer.zero_grad()
                    q_loss.backward()
                    q_optimizer.step()
                    info["posterior_loss"] = q_loss.item()
        if callback is not None:
            callback(ppo.num_timesteps, ppo, disc, info, snapshot)
    return ppo, disc, posterior


def semi_supervised_loss(posterior, labelled, e_obs, e_act, rng, config: GAILConfig, batch: int) -> torch.Tensor:
    """Ess-InfoGAIL's terms of Q's loss: λ₂ · cross-entropy on ``batch`` annotated pairs drawn from ``labelled``,
    plus λ₃ · the mean entropy of Q(· | s, a) on the expert pairs ``e_obs, e_act`` (absorbed ones left out)."""
    lab_obs, lab_act, lab_code = labelled
    pick = rng.integers(len(lab_obs), size=batch)
    supervised = F.cross_entropy(posterior(torch.as_tensor(lab_obs[pick]), torch.as_tensor(lab_act[pick])),
                                 torch.as_tensor(lab_code[pick]))
    live = ~absorbed(e_obs) if config.absorbing else np.ones(len(e_obs), bool)
    log_q = torch.log_softmax(posterior(torch.as_tensor(e_obs[live]), torch.as_tensor(e_act[live])), -1)
    entropy = -(log_q.exp() * log_q).sum(-1).mean()
    return config.label_weight * supervised + config.entropy_weight * entropy


def ppo_policy(ppo, code: int | None = None, n_codes: int = 0, deterministic: bool = True):
    """A trained PPO model (or its ``ppo.policy``) as our ``act(obs, ω)`` (deterministic: the Gaussian's mean,
    clipped), for :func:`~moirl_lite.evaluate.evaluate`. A GAIL learner knows one preference, so ω is not read;
    an InfoGAIL learner is told its latent ``code`` of ``n_codes``. A policy trained through an absorbing state (its
    observations one longer than the task's) sees live states with the flag 0. ``deterministic=False`` samples
    the Gaussian instead (the "sampled" protocol of Chapter 5's NMI)."""
    space, dim = ppo.action_space, ppo.observation_space.shape[0]
    one_hot = np.eye(n_codes, dtype=np.float32)[code] if n_codes else np.zeros(0, np.float32)

    def act(obs, pref):
        obs = np.asarray(obs, dtype=np.float32)
        flag = np.zeros(dim - len(obs) - len(one_hot), np.float32)  # 1 with an absorbing state, else 0
        obs = np.concatenate([obs, flag, one_hot])
        action, _ = ppo.predict(obs, deterministic=deterministic)
        return clip_actions(action, space).astype(np.float32)

    return act


def infogail_policy(ppo, preferences, codes, deterministic: bool = True):
    """An InfoGAIL learner as ``act(obs, ω)``: preference ``preferences[j]`` plays latent code ``codes[j]``.
    InfoGAIL's codes carry no preference, so someone has to say which code stands for which
    (:func:`moirl_lite.experiment.match_codes`)."""
    W = np.asarray(preferences, dtype=float)
    acts = [ppo_policy(ppo, int(c), len(W), deterministic) for c in codes]

    def act(obs, pref):
        j = int(np.argmin(np.abs(W - np.asarray(pref, dtype=float)).sum(1)))
        return acts[j](obs, pref)

    return act
