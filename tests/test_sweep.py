"""Sweep files (moirl_lite.sweep): the old scripts' job lists, bad files, "done", and runs that resume."""

import json
import os
import shlex
import shutil
import signal
import threading
import time
from pathlib import Path

import pytest

from moirl_lite import sweep
from moirl_lite.cli import main

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = ROOT / "tests/fixtures/sweeps"


def old_jobs(name: str) -> list[list[str]]:
    """What an old experiments/*.sh script ran, captured once (tests/fixtures/sweeps/capture.sh)."""
    lines = (FIXTURES / f"{name}.txt").read_text().splitlines()
    return [shlex.split(line)[2:] for line in lines]  # drop "-m moirl_lite"


def argvs(jobs, pattern=None):
    return [j.argv for j in (sweep.select(jobs, pattern) if pattern else [j for j in jobs if not j.optional])]


@pytest.mark.parametrize("toml, fixture, pattern", [
    ("dst", "dst", None), ("dst_pa", "dst_pa", None), ("replays", "replays", None),
    ("mujoco_experts", "mujoco_experts", None), ("mujoco_experts", "mujoco_experts_ant_humanoid", "[ah][nu]*/[ed]*"),
    ("mujoco", "mujoco", None), ("mujoco", "mujoco_300k", "*/moiq_beta5_300k_*"),
])
def test_sweep_files_reproduce_the_old_scripts(toml, fixture, pattern):
    expected = old_jobs(fixture)
    if fixture == "mujoco_experts_ant_humanoid":  # their experts' critic is scalar since issue 27
        at = lambda argv: argv.index("--keep-best") + 1
        expected = [argv[:at(argv)] + ["--critic", "scalar"] + argv[at(argv):] if argv[0] == "train-expert"
                    else argv for argv in expected]
    jobs = [j for j in sweep.load(ROOT / f"experiments/{toml}.toml") if "/candidates/" not in j.name]  # added later
    assert argvs(jobs, pattern) == expected


def test_the_ablations_are_the_old_scripts_optional_jobs():
    jobs = sweep.load(ROOT / "experiments/mujoco.toml")
    later = ("300k", "absorbing", "width", "demos", "consensus", "vector_reg", "a7", "ant/")  # added after the scripts
    chosen = [j.argv for j in jobs if j.optional and not any(k in j.name for k in later)]
    assert chosen == old_jobs("mujoco_ablations")
    continued = sweep.select(jobs, "hopper/moiq_beta5_300k_seed1")[0]  # the old script's `cp` of the 100k checkpoint
    assert continued.start_from == "runs/mujoco/hopper/moiq_beta5_seed1/checkpoint.pt"


def test_mo_ant_learners_are_optional_and_in_a7s_setting():
    every = sweep.load(ROOT / "experiments/mujoco.toml")
    jobs = [j for j in every if j.name.startswith("ant/")]
    assert jobs and all(j.optional for j in jobs)  # a default sweep needs no Mo-Ant demonstrations
    moiq = sweep.select(jobs, "ant/a7/moiq_beta5_seed0")[0]
    hopper = sweep.select(every, "hopper/a7/moiq_beta5_seed0")[0]
    for flag in ("--steps", "--regularizer", "--select-episodes", "--beta", "--config"):
        assert moiq.flag(flag) == hopper.flag(flag), flag
    assert len(jobs) == 3 * (3 + 3 + 1) + 3 * 3  # a7 learners, IQ per preference, BC; transfer sweeps


def test_paper_full_covers_five_tasks_and_five_seeds():
    jobs = sweep.load(ROOT / "experiments/paper_full.toml")
    moiq = [j for j in jobs if "/moiq_beta5_seed" in j.name]
    assert sorted({j.name.split("/")[0] for j in moiq}) == ["ant", "halfcheetah", "hopper", "humanoid", "walker"]
    assert len(moiq) == 25 and len([j for j in jobs if j.stage == "experts"]) == 3 * 4 + 5
    assert {j.flag("--steps") for j in moiq if j.name.startswith(("halfcheetah", "walker", "humanoid"))} == {"1000000"}
    assert all(j.flag("--critic") == "scalar" for j in jobs if j.stage == "experts")  # the paper's SAC (A.7)


GOOD = """
[vars]
R = "results"
[[stage]]
name = "learners"
[[stage.grid]]
axes = [{ seed = [0, 1] }]
[[stage.grid.job]]
name = "bc_seed{seed}"
args = "train --algo bc --config configs/dst/bc.json --demos data/dst/demos.npz --seed {seed} --results {R}/bc_{seed}.json"
"""


@pytest.mark.parametrize("change, message", [
    (("[vars]", "[vars]\ncolour = 1\n[settings]"), "unknown key 'settings'"),
    (('name = "bc_seed{seed}"', 'name = "bc_seed{seed}"\nretry = 3'), "unknown key 'retry'"),
    (("--algo bc", "--algo gail2"), "invalid choice: 'gail2'"),
    (("bc_{seed}.json", "bc.json"), "both write results/bc.json"),
    (("{R}/", "{RESULTS}/"), "unknown variable {RESULTS}"),
    (("seed = [0, 1] }", "seed = [0, 1], w = [1] }"), "need equal lengths"),
    (("args =", "argz ="), "unknown key 'argz'"),
    (("[[stage]]", "[[stage]\n"), "not a readable TOML file"),
])
def test_bad_sweep_files_get_one_line_before_anything_runs(tmp_path, capsys, change, message):
    path = tmp_path / "bad.toml"
    path.write_text(GOOD.replace(*change))
    with pytest.raises(sweep.SweepError, match=message.replace("{", r"\{").replace("[", r"\[")):
        sweep.load(path)
    assert main(["sweep", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message.split()[-1].strip("'{}") in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]  # nothing written


def test_only_must_match_something(tmp_path):
    (tmp_path / "s.toml").write_text(GOOD)
    with pytest.raises(sweep.SweepError, match="matches no job"):
        sweep.select(sweep.load(tmp_path / "s.toml"), "moiq_*")


def test_done_means_same_command_and_configuration(tmp_path):
    from moirl_lite.provenance import write_results

    job = sweep.load(ROOT / "experiments/dst.toml")[-1]  # moiq_beta5_seed4
    root = tmp_path
    (root / "configs/dst").mkdir(parents=True)
    shutil.copy(ROOT / "configs/dst/moiq.json", root / "configs/dst/moiq.json")
    config = json.loads(json.dumps(sweep.planned_config(job)))
    reordered = job.argv[:1] + job.argv[-4:] + job.argv[1:-4]  # the same flags in another order
    write_results(root / job.results, {}, {"command": ["python", "-m", "moirl_lite", *reordered], "config": config})
    assert sweep.is_done(job, root)
    (root / "configs/dst/moiq.json").write_text(json.dumps({**json.loads((ROOT / "configs/dst/moiq.json").read_text()),
                                                           "critic_lr": 0.001}))
    assert not sweep.is_done(job, root)  # the configuration file changed: the job runs again


def test_an_adversarial_job_is_done_when_its_file_lacks_only_a_later_setting_at_its_default(tmp_path):
    from moirl_lite.provenance import write_results

    job = sweep.select(sweep.load(ROOT / "experiments/baselines.toml"), "dst/gail_pref0_seed0")[0]
    (tmp_path / "configs/dst").mkdir(parents=True)
    shutil.copy(ROOT / "configs/dst/gail.json", tmp_path / "configs/dst/gail.json")
    config = json.loads(json.dumps(sweep.planned_config(job)))
    older = {k: v for k, v in config.items() if k != "info_weight"}  # written before InfoGAIL's λ₁ existed
    write_results(tmp_path / job.results, {}, {"command": ["python", "-m", "moirl_lite", *job.argv], "config": older})
    assert sweep.is_done(job, tmp_path)
    write_results(tmp_path / job.results, {}, {"command": ["python", "-m", "moirl_lite", *job.argv],
                                               "config": {**older, "disc_lr": 0.001}})
    assert not sweep.is_done(job, tmp_path)


TINY = ("train --algo moiq --config configs/dst/moiq.json --steps 800 --warmup 100 --hidden 32,32 --batch-size 32 "
        "--eval-every 400 --checkpoint-every 200 --no-sweep --test-episodes 1 --demos data/dst/demos.npz --no-progress "
        "--seed {seed} --run-dir runs/{name} --results results/{name}.json")


def tiny_sweep(root: Path, n: int) -> Path:
    """A sweep root with the repository's configs and demonstrations and a sweep file of n tiny MOIQ jobs."""
    for part in ("configs", "data"):
        (root / part).symlink_to(ROOT / part)
    path = root / "tiny.toml"
    path.write_text(f'[[stage]]\nname = "tiny"\n[[stage.grid]]\naxes = [{{ seed = {list(range(n))} }}]\n'
                    f'[[stage.grid.job]]\nname = "moiq_seed{{seed}}"\nargs = "{TINY}"\n')
    return path


def comparable(path: Path) -> dict:
    """A results file without what differs between two runs of the same job: wall time, machine, resume step."""
    data = json.loads(path.read_text())
    for key in ("wall_time_s", "machine", "written"):
        data["provenance"].pop(key)
    for key in ("train_wall_time_s", "resumed_from"):
        data["results"].pop(key, None)
    return data


def kill_when_checkpointed(root: Path, run: str, parent: bool) -> threading.Thread:
    """Kill the training of ``run`` (or its parent, a Ray worker) once it has written a checkpoint."""
    def watch():
        ckpt = root / "runs" / run / "checkpoint.pt"
        while not ckpt.exists():
            time.sleep(0.05)
        for pid in os.listdir("/proc"):
            try:
                cmd = Path(f"/proc/{pid}/cmdline").read_bytes().decode()
                status = Path(f"/proc/{pid}/status").read_text()
            except OSError:
                continue
            if f"runs/{run}\x00" in cmd and "moirl_lite" in cmd:
                ppid = int(next(ln for ln in status.splitlines() if ln.startswith("PPid:")).split()[1])
                os.kill(ppid if parent else int(pid), signal.SIGKILL)
                return
    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    return thread


def test_local_sweep_runs_skips_and_resumes_a_killed_job(tmp_path):
    killed, clean = tmp_path / "killed", tmp_path / "clean"
    killed.mkdir(), clean.mkdir()
    jobs = sweep.load(tiny_sweep(killed, 2))
    watcher = kill_when_checkpointed(killed, "moiq_seed1", parent=False)
    outcomes = sweep.run_sweep(jobs, killed, workers=2, retries=1, progress=False)
    watcher.join(timeout=1)
    assert [(o.status, o.tries) for o in outcomes] == [("done", 1), ("done", 2)]  # the killed one ran twice
    again = sweep.run_sweep(jobs, killed, workers=2, progress=False)
    assert [o.status for o in again] == ["skipped", "skipped"]
    reference = sweep.load(tiny_sweep(clean, 2))
    assert [o.status for o in sweep.run_sweep(reference[1:], clean, workers=1, progress=False)] == ["done"]
    assert comparable(killed / "results/moiq_seed1.json") == comparable(clean / "results/moiq_seed1.json")
    assert json.loads((killed / "results/moiq_seed1.json").read_text())["results"]["resumed_from"] > 0  # not restarted


def test_failed_jobs_are_retried_reported_and_stop_later_stages(tmp_path):
    path = tiny_sweep(tmp_path, 1)
    text = path.read_text().replace("data/dst/demos.npz", "data/dst/missing.npz")
    path.write_text(text + '[[stage]]\nname = "after"\n[[stage.grid]]\n[[stage.grid.job]]\nname = "later"\n'
                    f'args = "{TINY.format(seed=5, name="later")}"\n')
    outcomes = sweep.run_sweep(sweep.load(path), tmp_path, workers=1, retries=1, progress=False)
    assert [(o.job.name, o.status, o.tries) for o in outcomes] == [("moiq_seed0", "failed", 2)]
    assert "missing.npz" in outcomes[0].error
    table = sweep.summary(outcomes, sweep.load(path))
    assert "not run  later" in table and table.endswith("0 done, 0 skipped, 1 failed, 1 not run")


def test_ray_sweep_on_a_local_cluster_resumes_a_killed_worker(tmp_path):
    ray = pytest.importorskip("ray", reason="Ray is optional: pip install -r requirements-ray.txt")
    killed, clean = tmp_path / "killed", tmp_path / "clean"
    killed.mkdir(), clean.mkdir()
    jobs = sweep.load(tiny_sweep(killed, 4))
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    try:
        watcher = kill_when_checkpointed(killed, "moiq_seed2", parent=True)  # the Ray worker, not the training
        outcomes = sweep.run_sweep(jobs, killed, backend="ray", retries=1, progress=False)
        watcher.join(timeout=1)
    finally:
        ray.shutdown()
    assert [o.status for o in outcomes] == ["done"] * 4 and [o.tries for o in outcomes] == [1, 1, 2, 1]
    assert all((killed / f"results/moiq_seed{s}.json").exists() for s in range(4))
    reference = sweep.load(tiny_sweep(clean, 4))
    sweep.run_sweep([reference[2]], clean, workers=1, progress=False)
    assert comparable(killed / "results/moiq_seed2.json") == comparable(clean / "results/moiq_seed2.json")
    assert json.loads((killed / "results/moiq_seed2.json").read_text())["results"]["resumed_from"] > 0  # not restarted


def test_a7_beta0_and_pa_jobs_write_both_actors_and_feed_both_transfer_sweeps():
    jobs = sweep.load(ROOT / "experiments/mujoco.toml")
    both = sweep.select(jobs, "walker/a7/moiq_pa_low_average1e-4_seed2")[0]
    assert both.flag("--trained-results") == "results/mujoco/walker/a7/moiq_pa_low_seed2.json"
    with pytest.raises(sweep.SweepError, match="matches no job"):  # one job writes the plain file
        sweep.select(jobs, "walker/a7/moiq_pa_low_seed2")
    for learner, flag in (("moiq_pa_low", "--trained-actor-out"), ("moiq_pa_low_average1e-4", "--actor-out")):
        transfer = sweep.select(jobs, f"walker/a7/transfer_{learner}_seed2")[0]
        assert transfer.flag("--actor") == both.flag(flag)
    assert set(both.outputs) >= {both.flag("--trained-results"), both.flag("--trained-actor-out")}
