"""What a training run depends on: :class:`TrainConfig`, validated in one place when it is built (Chapter 4).

Kept apart from the loop in :mod:`moirl_lite.train` so that the command line can check a configuration, and
refuse a bad one with a message naming the key, before torch is imported or any work starts.
"""

from __future__ import annotations

import json
import math
import numbers
from dataclasses import asdict, dataclass, field, fields

from .preferences import validate_preferences

class TrainingDiverged(RuntimeError):
    """A loss became NaN or infinite."""


ALGOS = ("sac", "moiq", "moiq_pa", "iq", "bc", "gail_sac")
SINGLE_PREFERENCE = ("iq", "gail_sac")  # one learner per preference, on that preference's demonstrations
CONSENSUS_GRAD = ("all", "own", "others")  # which rewards the consensus penalty moves (agents.iq.consensus_penalty)
CRITICS = ("vector", "scalar")  # what a SAC expert's critic learns (agents.sac.SAC)
REGULARIZERS = ("weighted", "vector")  # what MOIQ's χ² regularizer ψ penalizes (agents.iq.chi2_regularizer; paper A.7)


@dataclass
class TrainConfig:
    """Everything a run depends on. ``preferences`` are the training preferences ω_1..ω_n."""

    algo: str = "moiq"
    env_id: str = "moirl_lite/ContinuousDST-v0"
    preferences: list = field(default_factory=lambda: [[0.9, 0.1], [0.5, 0.5], [0.1, 0.9]])
    steps: int = 30_000  # environment steps (gradient steps for BC)
    seed: int = 0
    hidden: tuple = (256, 256)
    batch_size: int = 256  # policy rows; MOIQ/IQ add as many expert rows
    warmup: int = 1_000  # uniformly random actions before learning starts
    buffer_size: int = 1_000_000
    gamma: float = 0.99
    tau: float = 0.005
    # SAC
    lr: float = 3e-4
    alpha: float = 0.2  # SAC: initial temperature; MOIQ/IQ: fixed temperature
    learn_alpha: bool = True
    random_start: bool = False  # exploring starts (only ContinuousDST understands this)
    critic: str = "vector"  # SAC: "vector" learns Q ∈ ℝᵈ; "scalar" learns ωᵀQ alone, a single-objective SAC
    # MOIQ / IQ
    beta: float = 5.0
    critic_lr: float = 3e-4
    actor_lr: float = 3e-5
    reg_alpha: float = 0.5
    iq_loss: str = "value"
    absorbing: bool = False  # DAC's absorbing state after termination (see agents.iq)
    consensus_grad: str = "all"  # which rewards β's penalty moves: "all", "own" or "others" (agents.iq.consensus_penalty)
    regularizer: str = "weighted"  # ψ on ωᵀr ("weighted") or on every component of r ("vector"); paper A.7
    # GAIL with SAC as its generator (agents.gail_sac; SAC's settings above)
    disc_lr: float = 3e-4
    disc_grad_penalty: float = 10.0  # DAC's gradient penalty on the discriminator; 0 turns it off
    # MOIQ-PA (Algorithm 2): the posterior network P̂(ω|τ)
    window: int | None = None  # steps per posterior window; None = the whole trajectory
    posterior_lr: float = 1e-3
    posterior_every: int = 1  # episodes between posterior updates (Algorithm 2: every episode)
    posterior_steps: int = 1  # gradient steps per update
    posterior_batch: int = 64  # windows per step, half expert and half agent
    posterior_keep: int = 20  # the agent's most recent episodes kept per preference
    posterior_pretrain: int = 200  # steps on the annotated demonstrations before training starts
    expert_mix: str = "halves"  # "halves": Eq. 8's ½ρ_LE + ½ρ_e; "pooled": every demonstration weighs the same
    obs_norm: str = "box"  # "box": a bounded box onto [-1, 1]; "demos": unbounded dims standardized (observation_bounds)
    # bookkeeping
    eval_every: int = 5_000
    eval_episodes: int = 5
    # 0: the best network is the best periodic evaluation's; k > 0: the few best evaluations' networks are each
    # played k more episodes per preference (validation episodes) and the best of them is kept (experiment.select)
    select_episodes: int = 0
    # 0: evaluations play the actor being trained; τ > 0: they play the moving average of its weights,
    # ā ← (1 − τ)ā + τθ after every update (Polyak averaging, as the critics' targets), and keep that
    actor_average: float = 0.0
    # with actor_average > 0: also evaluate and keep the actor being trained, a second track of the same training
    evaluate_trained: bool = False
    checkpoint_every: int = 5_000

    def __post_init__(self):
        check_config(self)
        self.preferences = validate_preferences(self.preferences).tolist()
        self.hidden = tuple(int(h) for h in self.hidden)

    def to_dict(self) -> dict:
        return asdict(self)

    def to_dict_json(self) -> dict:
        """:meth:`to_dict` as a JSON round trip gives it (tuples become lists), to compare with a checkpoint's."""
        return json.loads(json.dumps(self.to_dict(), sort_keys=True))


#: Ranges of the numeric settings: (lowest, highest, whether the lowest is allowed). None: no bound.
_RANGES = {
    "steps": (1, None, True), "seed": (0, None, True), "batch_size": (1, None, True), "warmup": (0, None, True),
    "buffer_size": (1, None, True), "gamma": (0, 1, False), "tau": (0, 1, False), "lr": (0, None, False),
    "alpha": (0, None, False), "beta": (0, None, True), "critic_lr": (0, None, False), "actor_lr": (0, None, False),
    "reg_alpha": (0, None, False), "posterior_lr": (0, None, False), "posterior_every": (1, None, True),
    "posterior_steps": (1, None, True), "posterior_batch": (1, None, True), "posterior_keep": (1, None, True),
    "posterior_pretrain": (0, None, True), "eval_every": (1, None, True), "eval_episodes": (1, None, True),
    "checkpoint_every": (1, None, True), "select_episodes": (0, None, True), "disc_lr": (0, None, False),
    "disc_grad_penalty": (0, None, True), "actor_average": (0, 1, True),
}
_CHOICES = {"algo": ALGOS, "iq_loss": ("value", "v0"), "obs_norm": ("box", "demos"), "expert_mix": ("halves", "pooled"),
            "consensus_grad": CONSENSUS_GRAD, "regularizer": REGULARIZERS, "critic": CRITICS}


def _kind(f) -> str:
    return str(f.type).split("|")[0].strip()


def check_config(config: TrainConfig) -> None:
    """Raise ``ValueError`` naming the first setting of the wrong type or out of range.

    Types are strict: ``"absorbing": "false"`` is a string, not a boolean, and ``1.0`` is not a step count.
    """
    for f in fields(config):
        value, kind = getattr(config, f.name), _kind(f)
        if kind == "bool" and not isinstance(value, bool):
            raise ValueError(f"{f.name} must be true or false, got {value!r}.")
        if kind == "int" and f.name != "window":
            if isinstance(value, bool) or not isinstance(value, numbers.Integral):
                raise ValueError(f"{f.name} must be a whole number, got {value!r}.")
            setattr(config, f.name, value := int(value))
        if kind == "float":
            if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
                raise ValueError(f"{f.name} must be a finite number, got {value!r}.")
            setattr(config, f.name, value := float(value))
        if kind == "str" and not isinstance(value, str):
            raise ValueError(f"{f.name} must be a string, got {value!r}.")
        if f.name in _CHOICES and value not in _CHOICES[f.name]:
            raise ValueError(f"{f.name} must be one of {_CHOICES[f.name]}, got {value!r}.")
        if f.name in _RANGES:
            low, high, closed = _RANGES[f.name]
            if value < low or (value == low and not closed) or (high is not None and value > high):
                where = (f">= {low}" if closed else f"> {low}") + (f" and <= {high}" if high is not None else "")
                raise ValueError(f"{f.name} must be {where}, got {value!r}.")
    if config.window is not None and (isinstance(config.window, bool) or not isinstance(config.window, int)
                                      or config.window < 1):
        raise ValueError(f"window must be a whole number of steps >= 1, or null for whole trajectories; got {config.window!r}.")
    hidden = config.hidden
    if (not isinstance(hidden, (list, tuple)) or not hidden
            or any(isinstance(h, bool) or not isinstance(h, numbers.Integral) or h < 1 for h in hidden)):
        raise ValueError(f"hidden must be a list of layer widths >= 1, e.g. [256, 256]; got {hidden!r}.")
    if isinstance(config.preferences, (str, bytes, dict)) or not len(config.preferences):
        raise ValueError(f"preferences must be a list of preference vectors, got {config.preferences!r}.")
    if config.algo != "bc" and config.warmup >= config.steps:
        raise ValueError(f"warmup ({config.warmup}) must be smaller than steps ({config.steps}): "
                         "otherwise nothing is learned.")
    if config.buffer_size < config.batch_size:
        raise ValueError(f"buffer_size ({config.buffer_size}) must hold at least one batch ({config.batch_size}).")
    if config.critic != "vector" and config.algo != "sac":
        raise ValueError(f"critic {config.critic!r} is a SAC expert's setting (train-expert); {config.algo} has its "
                         "own critic.")
    if config.evaluate_trained and config.actor_average == 0:
        raise ValueError("evaluate_trained evaluates the trained actor beside its moving average: set actor_average "
                         "> 0 (without it the evaluations already play the trained actor).")


def config_from_dict(values: dict, source: str = "the configuration") -> TrainConfig:
    """A :class:`TrainConfig` from plain values (a JSON file's), refusing keys it does not know."""
    if not isinstance(values, dict):
        raise ValueError(f"{source} must be a JSON object of TrainConfig settings, not {type(values).__name__}.")
    refuse_unknown(values, TrainConfig, source)
    return TrainConfig(**values)


def refuse_unknown(values: dict, cls, source: str) -> None:
    """One line naming the keys of ``values`` that the dataclass ``cls`` has no field for, and its fields."""
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ValueError(f"{source}: unknown setting {', '.join(map(repr, unknown))}; "
                         f"{cls.__name__} has {', '.join(sorted(known))}.")
