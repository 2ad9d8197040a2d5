"""Bad input gets one line and loses nothing: ``python -m moirl_lite`` driven as a subprocess through bad inputs
and faults of every kind (README, "When something goes wrong").

Each case runs in its own copy of small fixtures and must end with exit code 2 and one line on stderr that names
the input and what is wrong, no traceback, every file byte-identical afterwards and nothing new written.
"""

import contextlib
import io
import os
import shutil
import subprocess
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from moirl_lite.config import project_root
from moirl_lite.demos import Demonstrations, collect_demonstrations, concatenate
from moirl_lite.envs.continuous_dst import ENV_ID

# one pytest-xdist worker runs the whole file: its module fixtures run each case once
pytestmark = pytest.mark.xdist_group("cli_faults")

PREFS = [[0.9, 0.1], [0.5, 0.5], [0.1, 0.9]]
TINY = ["--steps", "40", "--warmup", "10", "--hidden", "8", "--batch-size", "8", "--eval-every", "20",
        "--eval-episodes", "1", "--checkpoint-every", "10", "--no-progress", "--no-sweep", "--test-episodes", "1"]


def scripted(obs, pref):  # right until column 1 + 8ω₁, then down: a different treasure per preference
    return np.array([0.999, 0.0] if obs[0] < 1 + 8 * pref[0] else [0.0, 0.999], np.float32)


def _demos() -> Demonstrations:
    return concatenate(*[collect_demonstrations(scripted, ENV_ID, w, 10, seed=i) for i, w in enumerate(PREFS)])


def _with(demos: Demonstrations, **changes) -> Demonstrations:
    """A copy with some fields replaced, built without validation (the point is to write invalid files)."""
    fields = {k: getattr(demos, k) for k in demos.__dataclass_fields__}
    fields.update(changes)
    out = object.__new__(Demonstrations)
    out.__dict__.update(fields)
    return out


def _save_raw(demos: Demonstrations, path: Path) -> None:
    arrays = {k: getattr(demos, k) for k in demos.__dataclass_fields__ if k != "env_id"}
    np.savez(path, format=np.int64(1), env_id=np.str_(demos.env_id), **arrays)


def _actor(path: Path, env_id: str, obs_dim: int, act_dim: int, prefs) -> None:
    import torch

    from moirl_lite.nets import Actor, save_actor

    torch.manual_seed(0)
    meta = {"obs_dim": obs_dim, "act_dim": act_dim, "pref_dim": len(prefs[0]), "hidden": [8],
            "obs_low": None, "obs_high": None, "env_id": env_id, "preferences": prefs, "algo": "sac", "seed": 0}
    save_actor(Actor(obs_dim, act_dim, len(prefs[0]), (8,)), path, meta)


@pytest.fixture(scope="module")
def fixtures(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("faults")
    d = _demos()
    d.save(root / "demos.npz")
    d.select(np.arange(0, d.n_episodes, 2)).save(root / "fewer.npz")
    none_annotated = d.select(np.arange(d.n_episodes))
    none_annotated.annotated[:] = False
    none_annotated.save(root / "unannotated.npz")
    _save_raw(_with(d, obs=d.obs[:, :1], next_obs=d.next_obs[:, :1]), root / "obs1.npz")
    _save_raw(_with(d, act=d.act[:, :1]), root / "act1.npz")
    flags = d.terminated.copy()
    flags[0] = True  # an end flag inside the first trajectory
    _save_raw(_with(d, terminated=flags), root / "early_end.npz")
    empty = {k: getattr(d, k)[:0] for k in ("obs", "act", "reward", "next_obs", "terminated", "truncated",
                                             "lengths", "preference", "label", "annotated")}
    _save_raw(_with(d, **empty), root / "empty.npz")
    three = np.full((d.n_episodes, 3), 1 / 3)
    _save_raw(_with(d, reward=np.concatenate([d.reward, d.reward[:, :1]], 1), preference=three, label=three),
              root / "reward3.npz")
    (root / "junk.npz").write_bytes(b"PK\x03\x04 this is not a zip archive")
    (root / "junk.pt").write_bytes(b"not an actor")
    _actor(root / "expert.pt", ENV_ID, 2, 2, [[0.9, 0.1]])
    _actor(root / "hopper.pt", "mo-hopper-v5", 11, 3, [[0.8, 0.1, 0.1]])
    (root / "good.json").write_text('{"beta": 2.0}')
    for name, text in {"absorbing_str": '{"absorbing": "false"}', "alpha_neg": '{"alpha": -0.1}',
                       "buffer4": '{"buffer_size": 4}', "steps_str": '{"steps": "ten"}',
                       "unknown_key": '{"betta": 5}', "list": "[1, 2]", "not_json": "{beta: 5",
                       "iq_loss": '{"iq_loss": "chi"}', "hidden0": '{"hidden": [0, 16]}',
                       "window0": '{"window": 0}', "steps0": '{"steps": 0}'}.items():
        (root / f"{name}.json").write_text(text)
    (root / "afile").write_text("a file where a folder should be")
    (root / "adir").mkdir()
    (root / "notes.txt").write_text("the user's own file")
    from moirl_lite.cli import run

    run(["train", "--algo", "bc", "--demos", str(root / "demos.npz"), *TINY, "--run-dir", str(root / "run")])
    run(["train", "--algo", "moiq_pa", "--demos", str(root / "demos.npz"), *TINY, "--regime", "low",
         "--run-dir", str(root / "run_pa")])
    assert (root / "run" / "checkpoint.pt").exists() and (root / "run_pa" / "checkpoint.pt").exists()
    return root


def T(*extra):  # a small train command on the fixtures
    return ["train", "--demos", "demos.npz", *TINY, *extra]


# (id, argv, what the one line must say). Categories: 1 one line · 2 data that does not fit · 3 hidden labels ·
# 4 outputs that would clobber inputs · 5 checked before training · 6 resume checks · 7 configuration values.
CASES = [
    # 1. user errors are one line, naming the input
    ("missing-demos", ["train", "--algo", "bc", "--demos", "nope.npz"], "--demos nope.npz: no such file"),
    ("junk-demos", ["train", "--algo", "bc", "--demos", "junk.npz"], "junk.npz: not a readable demonstration file"),
    ("demos-is-a-folder", ["train", "--algo", "bc", "--demos", "adir"], "--demos adir: not a file"),
    ("junk-actor", ["evaluate", "--actor", "junk.pt", "--demos", "demos.npz"], "junk.pt: not a saved actor"),
    ("missing-actor", ["replay", "--actor", "gone.pt"], "--actor gone.pt: no such file"),
    ("preference-not-numbers", ["train-expert", "--preference", "0.9,x", "--out", "e.pt"], "--preference '0.9,x'"),
    ("preference-off-simplex", ["train-expert", "--preference", "0.7,0.7", "--out", "e.pt"], "sum"),
    ("unknown-env", ["train-expert", "--preference", "0.5,0.5", "--env-id", "NoSuchEnv-v9", "--out", "e.pt"],
     "env_id 'NoSuchEnv-v9'"),
    ("unknown-regime", T("--algo", "moiq_pa", "--regime", "lots"), "regime 'lots'"),
    ("true-preferences-length", ["disentangle", "--actor", "expert.pt", "--demos", "demos.npz",
                                 "--true-preferences", "0.9,0.1;0.1,0.9"], "--true-preferences names 2"),
    # 2. data must fit the run
    ("obs-size", T("--algo", "bc"), None),  # placeholder replaced below (the file name is the input)
    ("act-size", ["train", "--algo", "bc", "--demos", "act1.npz", *TINY], "action size is 1, expected 2"),
    ("other-env-demos", T("--algo", "bc", "--env-id", "mo-hopper-v5"), "demonstrations are from 'moirl_lite/ContinuousDST-v0'"),
    ("reward-size", ["train", "--algo", "bc", "--demos", "reward3.npz", *TINY], "reward dimension is 3, expected 2"),
    ("empty-demos", ["train", "--algo", "bc", "--demos", "empty.npz", *TINY], "empty.npz: holds no trajectories"),
    ("end-flag-inside", ["train", "--algo", "bc", "--demos", "early_end.npz", *TINY], "inside a trajectory"),
    ("experts-two-envs", ["collect", "--experts", "expert.pt", "hopper.pt", "--out", "d.npz"], "different environments"),
    ("labels-not-trained", T("--algo", "moiq", "--preferences", "0.8,0.2;0.2,0.8"), "not among the training preferences"),
    ("preference-dims", T("--algo", "moiq", "--preferences", "0.5,0.3,0.2"), "objectives"),
    ("evaluate-other-env", ["evaluate", "--actor", "hopper.pt", "--demos", "demos.npz"],
     "demonstrations are from 'moirl_lite/ContinuousDST-v0', not 'mo-hopper-v5'"),
    # 3. a learner never reads labels it was not given
    ("moiq-low", T("--algo", "moiq", "--regime", "low"), "moiq learns from every demonstration's label"),
    ("moiq-noisy", T("--algo", "moiq", "--regime", "noisy"), "are not annotated"),
    ("iq-low", T("--algo", "iq", "--regime", "low", "--preferences", "0.9,0.1"), "are not annotated"),
    ("bc-unannotated", ["train", "--algo", "bc", "--demos", "unannotated.npz", *TINY], "30 of 30 are not annotated"),
    # 4. an output never replaces an input
    ("results-is-demos", T("--algo", "bc", "--results", "demos.npz"), "--results demos.npz is also the input --demos"),
    ("actor-out-is-demos", T("--algo", "bc", "--actor-out", "demos.npz"), "is also the input --demos"),
    ("collect-out-is-expert", ["collect", "--experts", "expert.pt", "--out", "expert.pt"], "--out expert.pt is also the input"),
    ("collect-results-is-expert", ["collect", "--experts", "expert.pt", "--out", "d.npz", "--results", "expert.pt"],
     "--results expert.pt is also the input"),
    ("out-is-config", ["train-expert", "--preference", "0.5,0.5", "--config", "good.json", "--out", "good.json"],
     "--out good.json is also the input --config"),
    ("evaluate-results-is-actor", ["evaluate", "--actor", "expert.pt", "--demos", "demos.npz", "--results", "expert.pt"],
     "is also the input --actor"),
    ("same-output-twice", T("--algo", "bc", "--actor-out", "x.out", "--results", "x.out"), "give each output its own file"),
    ("results-via-other-path", T("--algo", "bc", "--results", "adir/../demos.npz"), "is also the input --demos"),
    # 5. everything that can be checked is checked before training
    ("actor-out-folder", T("--algo", "bc", "--actor-out", "adir"), "--actor-out adir: is a folder"),
    ("results-under-a-file", T("--algo", "bc", "--results", "afile/r.json"), "afile is a file"),
    ("test-episodes-0", T("--algo", "bc", "--test-episodes", "0"), "--test-episodes 0: must be at least 1"),
    ("disentangle-negative", T("--algo", "moiq_pa", "--disentangle", "-1"), "--disentangle -1: must be at least 0"),
    ("collect-episodes-0", ["collect", "--experts", "expert.pt", "--episodes", "0", "--out", "d.npz"], "--episodes 0"),
    ("run-dir-is-a-file", T("--algo", "bc", "--run-dir", "afile"), "--run-dir afile: is a file"),
    ("negative-seed", ["collect", "--experts", "expert.pt", "--seed", "-1", "--out", "d.npz"], "--seed -1"),
    ("render-every-0", ["render", "--actor", "expert.pt", "--every", "0", "--out", "g.gif"], "--every 0"),
    ("reward-check-not-a-checkpoint", ["reward-check", "--checkpoint", "demos.npz", "--demos", "demos.npz"],
     "demos.npz: not a training checkpoint"),
    ("reward-check-results-is-checkpoint", ["reward-check", "--checkpoint", "expert.pt", "--demos", "demos.npz",
                                            "--results", "expert.pt"], "is also the input --checkpoint"),
    ("collect-out-folder", ["collect", "--experts", "expert.pt", "--out", "adir"], "--out adir: is a folder"),
    # 6. resuming checks what the run learned from
    ("resume-other-demos", ["train", "--algo", "bc", "--demos", "fewer.npz", *TINY, "--run-dir", "run"], "other demonstrations"),
    ("resume-other-regime", T("--algo", "moiq_pa", "--regime", "imbalanced:10,5,1", "--run-dir", "run_pa"),
     "other demonstrations"),
    ("resume-other-config", T("--algo", "bc", "--lr", "0.01", "--run-dir", "run"), "different configuration"),
    # 7. configuration values: types and ranges, named
    ("config-absorbing-string", T("--algo", "moiq", "--config", "absorbing_str.json"), "absorbing must be true or false"),
    ("config-negative-alpha", T("--algo", "moiq", "--config", "alpha_neg.json"), "alpha must be > 0"),
    ("config-tiny-buffer", T("--algo", "moiq", "--config", "buffer4.json"), "buffer_size (4) must hold at least one batch (8)"),
    ("config-steps-string", T("--algo", "moiq", "--config", "steps_str.json", ), None),  # flags win: see below
    ("config-unknown-key", T("--algo", "moiq", "--config", "unknown_key.json"), "unknown setting 'betta'"),
    ("config-a-list", T("--algo", "moiq", "--config", "list.json"), "must be a JSON object"),
    ("config-not-json", T("--algo", "moiq", "--config", "not_json.json"), "not_json.json: not JSON"),
    ("config-iq-loss", T("--algo", "moiq", "--config", "iq_loss.json"), "iq_loss must be one of"),
    ("config-hidden-0", ["train", "--algo", "bc", "--demos", "demos.npz", "--config", "hidden0.json", "--steps", "20"],
     "hidden must be a list of layer widths"),
    ("config-window-0", T("--algo", "moiq_pa", "--config", "window0.json"), "window must be"),
    ("flag-steps-0", ["train", "--algo", "bc", "--demos", "demos.npz", "--steps", "0"], "--steps 0: must be at least 1"),
    ("config-steps-0", ["train", "--algo", "bc", "--demos", "demos.npz", "--config", "steps0.json"], "steps must be >= 1"),
    ("flag-warmup-steps", ["train", "--algo", "moiq", "--demos", "demos.npz", "--steps", "50", "--warmup", "50"],
     "warmup (50) must be smaller than steps (50)"),
    ("flag-hidden-0", ["train", "--algo", "bc", "--demos", "demos.npz", "--hidden", "0"], "hidden must be"),
    ("flag-select-episodes-negative", T("--algo", "bc", "--select-episodes", "-1"), "select_episodes must be >= 0"),
    ("gail-select-episodes", ["train", "--algo", "gail", "--demos", "demos.npz", "--preferences", "0.9,0.1",
                              "--select-episodes", "3"], "does not take --select-episodes"),
]
CASES = [c for c in CASES if c[2] is not None] + [
    ("obs-size", ["train", "--algo", "bc", "--demos", "obs1.npz", *TINY], "obs1.npz: observation size is 1, expected 2"),
    ("config-steps-string", ["train", "--algo", "moiq", "--demos", "demos.npz", "--config", "steps_str.json"],
     "steps must be a whole number"),
]


def _snapshot(folder: Path) -> dict:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _run(fixtures: Path, work: Path, argv) -> tuple[subprocess.CompletedProcess, dict, dict]:
    shutil.copytree(fixtures, work)
    before = _snapshot(work)
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MOIRL_FAST": "1", "PYTHONPATH": str(project_root())}
    env.pop("MOIRL_DEBUG", None)
    proc = subprocess.run([sys.executable, "-m", "moirl_lite", *argv], cwd=work, env=env, capture_output=True,
                          text=True, timeout=120)
    return proc, before, _snapshot(work)


@dataclass
class Outcome:
    returncode: int
    stdout: str
    stderr: str


def _run_here(fixtures: Path, work: Path, argv) -> tuple[Outcome, dict, dict]:
    """:func:`_run` in this process: ``moirl_lite.cli.main``, the function ``python -m moirl_lite`` calls, in a
    copy of the fixtures, with its output captured. Saves a second of imports per case; an exception that
    escapes ``main`` is recorded as a traceback on stderr, as a subprocess would show it."""
    import torch

    from moirl_lite.cli import main

    shutil.copytree(fixtures, work)
    before = _snapshot(work)
    out, err = io.StringIO(), io.StringIO()
    cwd, threads, debug = os.getcwd(), torch.get_num_threads(), os.environ.pop("MOIRL_DEBUG", None)
    os.chdir(work)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main(list(argv))
            except SystemExit as stop:  # argparse's own errors
                code = stop.code
            except BaseException:  # noqa: BLE001 - what a subprocess would print
                traceback.print_exc()
                code = 1
    finally:
        os.chdir(cwd)
        torch.set_num_threads(threads)
        if debug is not None:
            os.environ["MOIRL_DEBUG"] = debug
    return Outcome(code, out.getvalue(), err.getvalue()), before, _snapshot(work)


@pytest.fixture(scope="module")
def outcomes(fixtures, tmp_path_factory):
    base = tmp_path_factory.mktemp("runs")
    return {name: _run_here(fixtures, base / name, argv) for name, argv, _ in CASES}


def test_the_command_line_itself_ends_a_bad_input_in_one_line_and_exit_2(fixtures, tmp_path):
    proc, before, after = _run(fixtures, tmp_path / "w", ["train", "--algo", "bc", "--demos", "nope.npz"])
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert proc.returncode == 2 and len(lines) == 1 and "--demos nope.npz: no such file" in lines[0]
    assert after == before


def test_there_are_at_least_40_cases_over_all_seven_categories():
    assert len(CASES) >= 40 and len({name for name, *_ in CASES}) == len(CASES)


@pytest.mark.parametrize("name, argv, says", CASES, ids=[c[0] for c in CASES])
def test_a_bad_input_ends_in_one_line_and_exit_2_and_touches_nothing(outcomes, name, argv, says):
    proc, before, after = outcomes[name]
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert proc.returncode == 2, f"exit {proc.returncode}; stderr: {proc.stderr[-2000:]}"
    assert "Traceback" not in proc.stderr and len(lines) == 1, proc.stderr[-2000:]
    assert lines[0].startswith("python -m moirl_lite ") and "error:" in lines[0]
    assert says in lines[0], lines[0]
    assert after == before, f"files changed or appeared: {sorted(set(after) ^ set(before)) or 'contents changed'}"


def test_debug_shows_the_traceback(fixtures, tmp_path):
    proc, *_ = _run(fixtures, tmp_path / "w", ["--debug", "train", "--algo", "bc", "--demos", "junk.npz"])
    assert proc.returncode != 0 and "Traceback" in proc.stderr and "DemoFileError" in proc.stderr


def test_a_results_file_is_written_atomically_beside_the_users_own_files(fixtures, tmp_path):
    """A run that succeeds writes its results and nothing else: a user's r.tmp or r.json.part beside r.json
    (the old code wrote through r.tmp and deleted it) is left as it was."""
    work = tmp_path / "w"
    shutil.copytree(fixtures, work)
    for name in ("r.tmp", "r.json.part", ".r.json.part"):
        (work / name).write_text("mine")
    proc = subprocess.run([sys.executable, "-m", "moirl_lite", "replay", "--actor", "expert.pt", "--episodes", "1",
                           "--results", "r.json"], cwd=work, capture_output=True, text=True, timeout=120,
                          env={**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(project_root())})
    assert proc.returncode == 0, proc.stderr
    assert all((work / name).read_text() == "mine" for name in ("r.tmp", "r.json.part", ".r.json.part"))
    assert sorted(p.name for p in work.iterdir() if p.name.startswith((".r", "r."))) == [".r.json.part", "r.json",
                                                                                      "r.json.part", "r.tmp"]
