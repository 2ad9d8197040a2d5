"""``python -m moirl_lite``: train experts, collect demonstrations, train MOIQ / IQ / BC, evaluate, measure
disentanglement, and run a sweep file of such commands (``moirl_lite.sweep``).

Every command writes a results file (JSON) with provenance: the command line, the full config,
the seed, the git commit, the wall time, the machine and library versions. Training commands
checkpoint into ``--run-dir`` and resume from it when run again. Options come from flags or from
``--config file.json`` (flags win). Taught in Chapter 4; the exact commands behind the book's
results are in ``results/README.md``.

  python -m moirl_lite train-expert --preference 0.9,0.1 --steps 20000 --out data/dst/expert_0.pt
  python -m moirl_lite collect --experts data/dst/expert_*.pt --episodes 10 --out data/dst/demos.npz
  python -m moirl_lite train --algo moiq --demos data/dst/demos.npz --seed 0 --results results/dst/moiq_s0.json
  python -m moirl_lite evaluate --actor runs/moiq_s0/actor.pt --demos data/dst/demos.npz --results r.json
  python -m moirl_lite render --actor data/mujoco/halfcheetah/expert_0.pt --out gait.gif
  python -m moirl_lite replay --actor data/mujoco/walker/expert_0.pt --seed 0 --results replay.json
  python -m moirl_lite sweep experiments/dst.toml --dry-run
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import fields, replace
from pathlib import Path
from typing import TYPE_CHECKING

from .files import check_folder, check_input, check_output
from .train_config import (
    CONSENSUS_GRAD,
    CRITICS,
    REGULARIZERS,
    SINGLE_PREFERENCE,
    TrainConfig,
    config_from_dict,
)

if TYPE_CHECKING:
    from .agents.gail import GAILConfig

# Heavy modules (torch, gymnasium, MuJoCo) are imported inside the commands, after the arguments, paths and
# configuration have been checked: a bad input is refused in a second, before any work starts.


def _preferences(text: str, flag: str = "--preferences") -> list[list[float]]:
    """``"0.9,0.1;0.5,0.5"`` → [[0.9, 0.1], [0.5, 0.5]]."""
    try:
        prefs = [[float(x) for x in part.split(",")] for part in text.split(";") if part.strip()]
    except ValueError:
        raise ValueError(f"{flag} {text!r}: not numbers; write e.g. 0.9,0.1;0.5,0.5.") from None
    if not prefs:
        raise ValueError(f"{flag} {text!r}: no preference given.")
    return prefs


def _widths(text: str) -> tuple[int, ...]:
    return tuple(int(x) for x in text.split(","))


def _config(args, **overrides) -> TrainConfig:
    values = {}
    if getattr(args, "config", None):
        try:
            values = json.loads(Path(args.config).read_text())
        except json.JSONDecodeError as err:
            raise ValueError(f"--config {args.config}: not JSON ({err}).") from None
        if not isinstance(values, dict):
            raise ValueError(f"--config {args.config}: must be a JSON object of TrainConfig settings.")
    for f in fields(TrainConfig):
        flag = getattr(args, f.name, None)
        if flag is not None:
            values[f.name] = flag
    values.update(overrides)
    source = f"--config {args.config}" if getattr(args, "config", None) else "the flags"
    try:
        return config_from_dict(values, source)
    except ValueError as err:
        raise ValueError(str(err) if str(err).startswith(source) else f"{source}: {err}") from None


def _spaces(env_id: str) -> dict:
    """The observation, action and reward sizes of an environment, to check data against (Chapter 4)."""
    from .envs.preference import make_env

    env = make_env(env_id)
    dims = {"obs_dim": env.observation_space.shape[0], "act_dim": env.action_space.shape[0],
            "reward_dim": env.unwrapped.reward_space.shape[0]}
    env.close()
    return dims


def _load_demos(path, env_id: str):
    """Demonstrations validated against the environment they are used on (spaces and reward size)."""
    from .demos import Demonstrations

    return Demonstrations.load(path, env_id=env_id, **_spaces(env_id))


def _check_objectives(preferences, demos, env_id: str) -> None:
    """One-line refusal of preferences whose length is not the demonstrations' number of objectives."""
    if len(preferences[0]) != demos.reward_dim:
        raise ValueError(f"--preferences have {len(preferences[0])} objectives; {env_id} has {demos.reward_dim}.")


def _add_train_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", help="JSON file with TrainConfig fields; flags override it")
    p.add_argument("--env-id", dest="env_id")
    p.add_argument("--steps", type=int)
    p.add_argument("--seed", type=int)
    p.add_argument("--hidden", type=_widths, help="layer widths, e.g. 256,256")
    p.add_argument("--batch-size", dest="batch_size", type=int)
    p.add_argument("--warmup", type=int)
    p.add_argument("--alpha", type=float)
    p.add_argument("--beta", type=float)
    p.add_argument("--actor-lr", dest="actor_lr", type=float)
    p.add_argument("--critic-lr", dest="critic_lr", type=float)
    p.add_argument("--lr", type=float)
    p.add_argument("--iq-loss", dest="iq_loss", choices=["value", "v0"])
    p.add_argument("--consensus-grad", dest="consensus_grad", choices=CONSENSUS_GRAD,
                   help="which rewards the consensus penalty moves (MOIQ; Chapter 6's ablation)")
    p.add_argument("--regularizer", choices=REGULARIZERS,
                   help="χ² on the scalarized reward ωᵀr ('weighted') or on every reward component ('vector'); A.7")
    p.add_argument("--absorbing", action=argparse.BooleanOptionalAction, default=None,
                   help="DAC absorbing state after termination (MOIQ/IQ)")
    p.add_argument("--obs-norm", dest="obs_norm", choices=["box", "demos"],
                   help="'demos': standardize unbounded observation dimensions by the demonstrations' states")
    p.add_argument("--actor-average", dest="actor_average", type=float, metavar="TAU",
                   help="evaluate and keep the moving average of the actor's weights, updated by this Polyak "
                        "rate after every update (default 0: the actor being trained)")
    p.add_argument("--eval-every", dest="eval_every", type=int)
    p.add_argument("--eval-episodes", dest="eval_episodes", type=int)
    p.add_argument("--checkpoint-every", dest="checkpoint_every", type=int)
    p.add_argument("--run-dir", dest="run_dir", help="checkpoints go here; an existing checkpoint is resumed")
    p.add_argument("--no-progress", action="store_true")


def _expert_config(args) -> TrainConfig:
    return _config(args, algo="sac", preferences=_preferences(args.preference, "--preference"),
                   random_start=not args.fixed_start)


def _learner_config(args) -> tuple[TrainConfig, list]:
    """The learner's configuration and the demonstrators' true preferences (the noisy regime tells it others)."""
    from . import annotation

    overrides = {"algo": args.algo}
    if args.preferences:
        overrides["preferences"] = _preferences(args.preferences)
    config = _config(args, **overrides)
    if getattr(args, "trained_results", None):
        if config.actor_average == 0:
            raise ValueError("--trained-results is the trained actor's results beside its moving average's: "
                             "give --actor-average too.")
        config = replace(config, evaluate_trained=True)
    elif config.evaluate_trained:
        raise ValueError("evaluate_trained writes the trained actor's results to --trained-results: give it.")
    true_prefs = config.preferences
    if args.regime == "noisy":  # the learner is told Table 4's wrong preferences
        config = replace(config, preferences=annotation.label_preferences("noisy", true_prefs))
    return config, true_prefs


GAIL_FLAGS = ("steps", "seed", "hidden", "eval_every", "eval_episodes", "checkpoint_every")  # shared with TrainConfig


ADVERSARIAL = ("gail", "infogail", "ess_infogail")  # the learners whose settings are agents.gail.GAILConfig


def _gail_config(args) -> tuple[dict, GAILConfig]:
    """GAIL's or InfoGAIL's ``config`` block (settings, environment, preferences) and its :class:`GAILConfig`.
    GAIL learns one preference; InfoGAIL one latent code per preference, from all of them at once."""
    from .agents.gail import GAILConfig

    try:
        values = json.loads(Path(args.config).read_text()) if args.config else {}
    except json.JSONDecodeError as err:
        raise ValueError(f"--config {args.config}: not JSON ({err}).") from None
    if not isinstance(values, dict):
        raise ValueError(f"--config {args.config}: must be a JSON object of GAILConfig settings.")
    other = [f.name for f in fields(TrainConfig) if f.name not in GAIL_FLAGS + ("algo", "env_id", "preferences")
             and getattr(args, f.name, None) is not None]
    if other:
        raise ValueError(f"--algo {args.algo} does not take --{other[0].replace('_', '-')}; its settings are "
                         f"{', '.join('--' + f.replace('_', '-') for f in GAIL_FLAGS)} and --config.")
    disentangle = ("--disentangle", args.disentangle if args.algo == "gail" else None)  # one preference: no NMI
    unsupported = [flag for flag, given in (("--actor-out", args.actor_out), disentangle,
                                            ("--keep-paths", args.keep_paths),
                                            ("--trained-results", args.trained_results)) if given]
    if unsupported:
        raise ValueError(f"--algo {args.algo} does not take {unsupported[0]} yet (its policy is a PPO model, "
                         "not an Actor).")
    env_id = values.pop("env_id", None) or args.env_id
    values.pop("algo", None)
    values.update({f: getattr(args, f) for f in GAIL_FLAGS if getattr(args, f, None) is not None})
    file_prefs = values.pop("preferences", None)
    prefs = _preferences(args.preferences) if args.preferences else file_prefs
    if not env_id or not prefs:
        raise ValueError(f"--algo {args.algo} needs an environment and preferences: give --env-id and --preferences.")
    if args.algo == "gail" and len(prefs) != 1:
        raise ValueError("--algo gail learns one preference: give one --preferences.")
    if args.algo != "gail" and len(prefs) < 2:
        raise ValueError(f"--algo {args.algo} learns one latent code per preference: give at least two "
                         "--preferences.")
    config = GAILConfig.from_dict(values, f"--config {args.config}" if args.config else "the flags")
    return {**config.to_dict(), "algo": args.algo, "env_id": env_id, "preferences": prefs, "regime": args.regime,
            "true_preferences": prefs}, config


def cmd_train_gail(args) -> dict:
    from . import annotation
    from .experiment import learn_gail, learn_infogail

    block, config = _gail_config(args)
    if args.regime != "as-is" and args.algo != "ess_infogail":
        raise ValueError(f"--algo {args.algo} learns from the demonstrations as they are: use --regime as-is.")
    all_demos = _load_demos(args.demos, block["env_id"])
    demos = annotation.apply_regime(all_demos, args.regime, config.seed)
    _check_objectives(block["preferences"], demos, block["env_id"])
    if args.algo != "gail":
        try:  # every demonstration's expert is one of the preferences, and (Ess) every preference has a label
            demos.preference_index(block["preferences"], "preference")
            if args.algo == "ess_infogail":
                from .agents.gail import labelled_pairs

                labelled_pairs(demos, block["preferences"])
        except ValueError as err:
            raise ValueError(f"--demos {args.demos} (--regime {args.regime}): {err}") from None
        out = learn_infogail(config, block["env_id"], block["preferences"], demos, args.run_dir, args.test_episodes,
                             args.disentangle or 0, args.algo == "ess_infogail", all_demos)
    else:
        out = learn_gail(config, block["env_id"], block["preferences"][0], demos, args.run_dir, args.test_episodes)
    out.update(regime=args.regime, annotated=int(demos.annotated.sum()), trajectories=int(demos.n_episodes))
    return {"config": block, "results": out}


def planned_train_config(args) -> dict | None:
    """The ``config`` block that ``train`` or ``train-expert`` with these arguments records (the sweep runner's
    test of "already done"); None for the other commands."""
    if args.command == "train-expert":
        return {**_expert_config(args).to_dict(), "keep_best": args.keep_best}
    if args.command == "train" and args.algo in ADVERSARIAL:
        return _gail_config(args)[0]
    if args.command == "train":
        config, true_prefs = _learner_config(args)
        return {**config.to_dict(), "regime": args.regime, "true_preferences": true_prefs}
    return None


def cmd_train_expert(args) -> dict:
    config = _expert_config(args)
    from .experiment import actor_meta, best_network, save_trained_actor
    from .nets import save_actor
    from .train import train

    score = (lambda row: row["scalar_return"][0]) if args.keep_best else None
    result = train(config, run_dir=args.run_dir, progress=not args.no_progress, score=score)
    if args.keep_best:  # the network of the best periodic evaluation, not the last one
        save_actor(best_network(result), args.out, actor_meta(config))
    else:
        save_trained_actor(result, args.out)
    return {"config": {**config.to_dict(), "keep_best": args.keep_best},
            "results": {"history": result.history, "actor": args.out, "best_step": result.best_step,
                        "train_wall_time_s": result.wall_time, "resumed_from": result.resumed_from}}


def cmd_collect(args) -> dict:
    from .experiment import collect_from_experts
    from .nets import load_actor

    experts, envs = [], {}
    for path in args.experts:
        actor, meta = load_actor(path)
        experts.append((actor, meta["preferences"][0]))
        envs.setdefault(meta["env_id"], path)
    if len(envs) > 1:
        raise ValueError("--experts are for different environments: "
                         + ", ".join(f"{path} for {env!r}" for env, path in envs.items()) + ".")
    (env_id,) = envs
    demos = collect_from_experts(experts, env_id, args.episodes, args.seed, args.deterministic)
    demos.save(args.out)
    R = demos.vector_returns()
    return {"config": {"experts": args.experts, "episodes": args.episodes, "seed": args.seed,
                       "deterministic": args.deterministic, "env_id": env_id},
            "results": {"demos": args.out, "vector_returns": R, "lengths": demos.lengths,
                        "preference": demos.preference}}


def cmd_train(args) -> dict:
    import numpy as np

    from . import annotation

    if args.algo in ADVERSARIAL:
        return cmd_train_gail(args)

    config, true_prefs = _learner_config(args)
    all_demos = _load_demos(args.demos, config.env_id)
    _check_objectives(true_prefs, all_demos, config.env_id)
    demos = annotation.apply_regime(all_demos, args.regime, config.seed)
    if config.algo not in SINGLE_PREFERENCE and demos.annotated.any():  # every label a learner reads must be a training preference
        try:
            demos.select(np.flatnonzero(demos.annotated)).preference_index(config.preferences, "label")
        except ValueError as err:
            raise ValueError(f"--demos {args.demos}: {err}") from None
    from .experiment import actor_disentanglement, actor_meta, best_network, learn_from_demos, train_classifier
    from .nets import save_actor
    from .replay import weights_digest

    result, out = learn_from_demos(config, demos, run_dir=args.run_dir, progress=not args.no_progress,
                                   sweep=not args.no_sweep, keep_paths=args.keep_paths, true_preferences=true_prefs,
                                   test_episodes=args.test_episodes, expert_demos=all_demos)
    trained = out.pop("trained", None)
    classifier = train_classifier(all_demos, true_prefs, seed=config.seed) if args.disentangle else None

    def finish(result, out: dict, actor_out) -> dict:  # one actor's results: NMI/ENT and its saved network
        out.update(regime=args.regime, annotated=int(demos.annotated.sum()), trajectories=int(demos.n_episodes))
        best = best_network(result)  # what the results' "best" scores and sweep describe
        if args.disentangle:  # Table 1: NMI/ENT of the best network's episodes, classified by a net fitted to all demos
            nmi_of = lambda mean: actor_disentanglement(best, all_demos, config.preferences, true_prefs,
                                                        args.disentangle, seed=config.seed, deterministic=mean,
                                                        classifier=classifier)  # seeded: one serves both protocols
            out["disentanglement"] = {**nmi_of(False), "mean action": nmi_of(True)}  # sampled, and Chapter 5's other
        if actor_out:
            save_actor(best, actor_out, actor_meta(config))
            out["actor_weights"] = weights_digest(best)  # which network the file holds (moirl_lite.replay)
        return out

    block = {**config.to_dict(), "regime": args.regime, "true_preferences": true_prefs}
    also = {args.trained_results: finish(result.trained, trained, args.trained_actor_out)} if trained else {}
    return {"config": block, "results": finish(result, out, args.actor_out), "also": also}


def _actor_and_demos(args):
    from .nets import load_actor

    actor, meta = load_actor(args.actor)
    return actor, meta, (_load_demos(args.demos, meta["env_id"]) if getattr(args, "demos", None) else None)


def cmd_disentangle(args) -> dict:
    from .experiment import actor_disentanglement

    actor, meta, demos = _actor_and_demos(args)
    prefs = _preferences(args.preferences) if args.preferences else meta["preferences"]
    true_prefs = _preferences(args.true_preferences, "--true-preferences") if args.true_preferences else prefs
    if len(true_prefs) != len(prefs):
        raise ValueError(f"--true-preferences names {len(true_prefs)} preferences for the actor's {len(prefs)}; "
                         "give one demonstrator preference per preference the actor is told, in the same order.")
    seed = meta["seed"] if args.seed is None else args.seed
    out = actor_disentanglement(actor, demos, prefs, true_prefs, args.episodes, seed, args.policy == "mean")
    return {"config": {"actor": args.actor, "demos": args.demos, "episodes": args.episodes, "policy": args.policy,
                       "preferences": prefs, "true_preferences": true_prefs, "seed": seed, "meta": meta},
            "results": {"disentanglement": out}}


def cmd_evaluate(args) -> dict:
    from .experiment import score_policy, sweep_policy

    actor, meta, demos = _actor_and_demos(args)
    out = {"scores": score_policy(actor, meta["env_id"], meta["preferences"], demos, args.episodes)}
    if not args.no_sweep:
        out["sweep"] = sweep_policy(actor, meta["env_id"])
    return {"config": {"actor": args.actor, "demos": args.demos, "episodes": args.episodes, "meta": meta},
            "results": out}


def cmd_replay(args) -> dict:
    from .replay import record_replay

    actor, meta, _ = _actor_and_demos(args)
    prefs = _preferences(args.preferences) if args.preferences else meta["preferences"]
    out = record_replay(actor, meta["env_id"], prefs, args.episodes, args.seed)
    return {"config": {"actor": args.actor, "episodes": args.episodes, "seed": args.seed, "preferences": prefs,
                       "meta": meta},
            "results": {"replay": out}}


def cmd_transfer(args) -> dict:
    from .experiment import sweep_policy

    actor, meta, _ = _actor_and_demos(args)
    return {"config": {"actor": args.actor, "episodes": args.episodes, "meta": meta},
            "results": {"sweep": sweep_policy(actor, meta["env_id"], args.episodes)}}


def cmd_reward_check(args) -> dict:
    from .consensus import learner_config, load_learner, read_checkpoint, reward_check

    state = read_checkpoint(args.checkpoint)
    config = learner_config(state, args.checkpoint)
    demos = _load_demos(args.demos, config.env_id)
    agent = load_learner(state, config, demos)
    check = reward_check(agent, demos, config.preferences, args.seed, args.policy_episodes)
    return {"config": {"checkpoint": args.checkpoint, "demos": args.demos, "seed": args.seed, "step": int(state["step"]),
                       "policy_episodes": args.policy_episodes, "run": config.to_dict()},
            "results": {"reward_check": check}}


def cmd_render(args) -> dict:
    from .evaluate import actor_policy, record_frames
    from .plotting import save_gif

    actor, meta, _ = _actor_and_demos(args)
    out, returns = Path(args.out), {}
    for j, w in enumerate(_preferences(args.preferences) if args.preferences else meta["preferences"]):
        frames, total = record_frames(actor_policy(actor), meta["env_id"], w, args.steps, args.every, args.seed)
        path = out.with_name(f"{out.stem}_{j}{out.suffix}")
        save_gif(frames, path)
        returns[str(path)] = {"preference": w, "vector_return": total.tolist(), "frames": len(frames)}
        print(f"wrote {path} ({len(frames)} frames)")
    return {"config": {"actor": args.actor, "steps": args.steps, "every": args.every, "seed": args.seed},
            "results": returns}


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m moirl_lite", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="command", required=True)

    p = sub.add_parser("train-expert", help="SAC expert for one preference (paper A.7)")
    _add_train_flags(p)
    p.add_argument("--preference", required=True, help="e.g. 0.9,0.1")
    p.add_argument("--fixed-start", action="store_true", help="no exploring starts")
    p.add_argument("--keep-best", dest="keep_best", action="store_true",
                   help="save the network of the best periodic evaluation instead of the last (tasks where SAC falls)")
    p.add_argument("--critic", choices=CRITICS,
                   help="'vector' (default): Q ∈ ℝᵈ; 'scalar': ωᵀQ alone, a single-objective SAC (Chapter 6.2)")
    p.add_argument("--out", required=True, help="where to save the expert's actor (.pt)")
    p.set_defaults(func=cmd_train_expert)

    p = sub.add_parser("collect", help="demonstrations from saved experts")
    p.add_argument("--experts", nargs="+", required=True)
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--deterministic", action="store_true", help="expert's mean action instead of sampling")
    p.add_argument("--out", required=True)
    p.set_defaults(func=cmd_collect)

    p = sub.add_parser("train", help="MOIQ, MOIQ-PA, IQ, BC or GAIL from demonstrations")
    _add_train_flags(p)
    p.add_argument("--algo", choices=["moiq", "moiq_pa", "iq", "bc", "gail", "infogail", "ess_infogail", "gail_sac"],
                   required=True,
                   help="gail: one preference, settings of agents.gail.GAILConfig in --config; infogail: one latent "
                        "code per preference, unlabelled, the same settings; ess_infogail: InfoGAIL taught by the "
                        "--regime's annotated demonstrations; gail_sac: GAIL with SAC as the generator "
                        "(agents.gail_sac), one preference")
    p.add_argument("--expert-mix", dest="expert_mix", choices=["halves", "pooled"],
                   help="MOIQ-PA expert batch: Eq. 8's two halves (default) or all demonstrations pooled")
    p.add_argument("--window", type=lambda v: None if v == "full" else int(v),
                   help="MOIQ-PA posterior window in steps, or 'full' (default: full)")
    p.add_argument("--demos", required=True)
    p.add_argument("--preferences", help="training preferences, e.g. '0.9,0.1;0.5,0.5;0.1,0.9' (IQ: one)")
    p.add_argument("--no-sweep", action="store_true")
    p.add_argument("--test-episodes", dest="test_episodes", type=int, default=10,
                   help="held-out episodes per preference that test the best network (results' 'test')")
    p.add_argument("--select-episodes", dest="select_episodes", type=int,
                   help="choose the best network among the 5 best periodic evaluations by this many validation "
                   "episodes per preference (default 0: the best periodic evaluation's network)")
    p.add_argument("--regime", default="as-is", help="annotation regime: as-is, full, low, one-percent, noisy or "
                   "imbalanced:x,y,z (Chapter 5), demos:k or demos:k/n (the first k per preference, all labelled; "
                   "every n-th step)")
    p.add_argument("--disentangle", type=int, default=0, metavar="EPISODES",
                   help="also report NMI/ENT (Table 1) from this many rollouts per preference")
    p.add_argument("--actor-out", dest="actor_out", help="save the best network here (.pt)")
    p.add_argument("--trained-results", dest="trained_results",
                   help="with --actor-average: also evaluate the actor being trained, and write its results here "
                        "(the same training, scored as a run without the average would be)")
    p.add_argument("--trained-actor-out", dest="trained_actor_out",
                   help="save the trained actor's best network here (.pt; with --trained-results)")
    p.add_argument("--keep-paths", dest="keep_paths", action="store_true",
                   help="store one evaluation episode's observations per preference (small envs only)")
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("disentangle", help="NMI/ENT of a saved actor (Table 1; Chapter 5)")
    p.add_argument("--actor", required=True)
    p.add_argument("--demos", required=True, help="the classifier is fitted to all of them, with true preferences")
    p.add_argument("--episodes", type=int, default=100, help="episodes per preference")
    p.add_argument("--policy", choices=["sampled", "mean"], default="sampled",
                   help="sample the stochastic policy (as train --disentangle does) or play its mean action")
    p.add_argument("--preferences", help="what the actor is told (default: its training preferences)")
    p.add_argument("--true-preferences", dest="true_preferences",
                   help="the demonstrators' preferences, in the same order (default: --preferences)")
    p.add_argument("--seed", type=int, help="classifier and sampling seed (default: the actor's training seed)")
    p.set_defaults(func=cmd_disentangle)

    p = sub.add_parser("evaluate", help="score a saved actor: returns, normalized return, transfer sweep")
    p.add_argument("--actor", required=True)
    p.add_argument("--demos", required=True)
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--no-sweep", action="store_true")
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser("replay", help="record a saved actor's mean-action episodes and digests (moirl_lite.replay)")
    p.add_argument("--actor", required=True)
    p.add_argument("--episodes", type=int, default=10, help="episodes per preference")
    p.add_argument("--seed", type=int, default=0, help="episode i starts from reset seed SEED + i")
    p.add_argument("--preferences", help="default: the actor's training preferences")
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser("transfer", help="the transfer sweep of a saved actor only (HV, EUM; Tables 3, 6)")
    p.add_argument("--actor", required=True)
    p.add_argument("--episodes", type=int, default=1)
    p.set_defaults(func=cmd_transfer)

    p = sub.add_parser("reward-check", help="every expert's demonstrations under a run's learned reward (Eq. 5/6)")
    p.add_argument("--checkpoint", required=True, help="a MOIQ, MOIQ-PA or IQ-Learn run folder's checkpoint.pt")
    p.add_argument("--demos", required=True, help="demonstrations, e.g. the run's own")
    p.add_argument("--seed", type=int, default=0, help="seed of the policy samples in V(s') and the episodes' resets")
    p.add_argument("--policy-episodes", type=int, default=3, dest="policy_episodes",
                   help="episodes per preference of the run's own actor, scored the same way (0: none)")
    p.set_defaults(func=cmd_reward_check)

    p = sub.add_parser("render", help="GIFs of a saved actor's gait, one per preference (MuJoCo; MUJOCO_GL=egl)")
    p.add_argument("--actor", required=True)
    p.add_argument("--preferences", help="default: the actor's training preferences")
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--every", type=int, default=4, help="keep every k-th frame")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True, help="e.g. gait.gif -> gait_0.gif, gait_1.gif, ...")
    p.set_defaults(func=cmd_render)

    for p in sub.choices.values():
        p.add_argument("--results", help="results file (JSON) to write")

    p = sub.add_parser("sweep", help="run a sweep file of jobs (experiments/*.toml), here or on a Ray cluster")
    p.add_argument("file", help="a sweep file, e.g. experiments/dst.toml")
    p.add_argument("--only", metavar="PATTERN", help="jobs whose name matches this glob, optional ones included")
    p.add_argument("--dry-run", action="store_true", help="list the jobs, their state and the estimated core-hours")
    p.add_argument("--backend", choices=["local", "ray"], default="local")
    p.add_argument("--jobs", type=int, help="jobs side by side (local; default: this machine's cores)")
    p.add_argument("--retries", type=int, default=1, help="tries after a failure (each resumes its checkpoint)")
    p.add_argument("--address", help="Ray cluster to join (default: start a local one for the run)")
    return ap


INPUTS = {"config": "--config", "demos": "--demos", "actor": "--actor", "checkpoint": "--checkpoint"}
OUTPUTS = {"out": "--out", "actor_out": "--actor-out", "results": "--results",
           "trained_results": "--trained-results", "trained_actor_out": "--trained-actor-out"}
AT_LEAST = {"episodes": 1, "test_episodes": 1, "disentangle": 0, "steps": 1, "every": 1, "policy_episodes": 0}


def check_arguments(args) -> None:
    """Everything that can be checked before work starts: counts, input files, output paths, ``--run-dir``.

    An output may not be a folder, sit under a file, or be one of the command's inputs; nothing is created."""
    for name, low in AT_LEAST.items():
        value = getattr(args, name, None)
        if value is not None and value < low:
            raise ValueError(f"--{name.replace('_', '-')} {value}: must be at least {low}.")
    for flag, needs in (("trained_results", "results"), ("trained_actor_out", "trained_results")):
        if getattr(args, flag, None) and not getattr(args, needs, None):
            raise ValueError(f"--{flag.replace('_', '-')} needs --{needs.replace('_', '-')} as well.")
    if getattr(args, "seed", None) is not None and args.seed < 0:
        raise ValueError(f"--seed {args.seed}: must be at least 0.")
    inputs = {flag: check_input(getattr(args, name), flag) for name, flag in INPUTS.items() if getattr(args, name, None)}
    for k, path in enumerate(getattr(args, "experts", None) or []):
        inputs[f"--experts #{k + 1}"] = check_input(path, "--experts")
    outputs = [(flag, getattr(args, name)) for name, flag in OUTPUTS.items() if getattr(args, name, None)]
    if args.command == "render":
        out = Path(args.out)
        outputs += [("--out", out.with_name(f"{out.stem}_{j}{out.suffix}")) for j in range(8)]
    seen = {}
    for flag, path in outputs:
        p = check_output(path, flag, inputs)
        if p.absolute() in seen:
            raise ValueError(f"{flag} {path} is also {seen[p.absolute()]}; give each output its own file.")
        seen[p.absolute()] = flag
    if getattr(args, "run_dir", None):
        check_folder(args.run_dir, "--run-dir")


def run(argv: list[str]) -> int:
    """Parse, check and run one command; raises on a bad input (what :func:`main` turns into one line)."""
    args = parser().parse_args(argv)
    if args.command == "sweep":
        from .sweep import main as sweep_main

        return sweep_main(args)
    check_arguments(args)
    import torch

    from .config import tune_allocator
    from .provenance import git_commit, provenance, write_results

    torch.set_num_threads(1)  # small networks: one thread is fastest, and runs can go side by side
    tune_allocator()  # a training process keeps its freed blocks: no page faults on every fresh activation
    start, git = time.perf_counter(), git_commit()  # the code as it was when the run started
    out = args.func(args)
    config = out["config"]
    config = config.to_dict() if isinstance(config, TrainConfig) else config
    if args.results:
        block = provenance(config, config.get("seed"), time.perf_counter() - start,
                           ["python", "-m", "moirl_lite", *argv], git=git)
        for path, results in {args.results: out["results"], **out.get("also", {})}.items():
            write_results(path, results, block)
            print(f"wrote {path}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """The command line: a user's mistake ends in one line on stderr and exit code 2 (argparse's convention),
    a diverged training in one line and exit code 1. ``--debug`` or ``MOIRL_DEBUG=1`` shows the traceback."""
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv or os.environ.get("MOIRL_DEBUG", "").strip() not in ("", "0")
    argv = [a for a in argv if a != "--debug"]
    from .train_config import TrainingDiverged

    try:
        return run(argv)
    except TrainingDiverged as err:
        if debug:
            raise
        print(f"python -m moirl_lite: {_one_line(err)}", file=sys.stderr)
        return 1
    except (ValueError, OSError) as err:
        if debug:
            raise
        name = next((a for a in argv if not a.startswith("-")), "")
        print(f"python -m moirl_lite {name}: error: {_one_line(err)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("python -m moirl_lite: interrupted; run the same command with the same --run-dir to resume.",
              file=sys.stderr)
        return 130


def _one_line(err: BaseException) -> str:
    text = " ".join(str(err).split()) or type(err).__name__
    if isinstance(err, OSError) and err.filename and str(err.filename) not in text:
        text = f"{err.filename}: {text}"
    return text
