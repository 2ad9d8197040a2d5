"""Experiments as data: a TOML sweep file expands to jobs, and one runner runs them here or on a Ray cluster.

A sweep file (``experiments/*.toml``) is a list of stages run in order; each stage is a list of grids; a grid
is a product of axes and a list of job templates. Every template is one ``python -m moirl_lite`` command line::

    [vars]                                   # {R}, {D}, ... in every template below
    R = "results/dst"

    [[stage]]
    name = "learners"
    [[stage.grid]]
    axes = [{ seed = [0, 1, 2] }]            # axes in loop order; keys of one axis are zipped
    [[stage.grid.job]]
    name = "bc_seed{seed}"
    args = "train --algo bc --config configs/dst/bc.json --seed {seed} --results {R}/bc_seed{seed}.json"

A template may have its own ``axes`` (innermost), whose values may be a ``;``-separated string template such
as ``"{prefs}"``; each key ``k`` also gives ``{k_index}``. ``optional = true`` leaves a template out unless
``--only`` names it; ``start_from`` copies a finished run's checkpoint into the job's ``--run-dir`` first.

A job is done when its ``--results`` file exists and was written by the same command with the same
configuration; a killed job resumes from its ``--run-dir`` checkpoint (``moirl_lite.train``). Everything is
checked before anything runs: unknown keys, a command line the CLI cannot parse, two jobs writing one file
(inputs are checked when a job starts: an earlier stage may make them).
Backends: ``local`` (threads that each wait on one subprocess, ``--jobs`` at a time) and ``ray`` (one Ray task
per job, on the shared filesystem of the cluster). Every file in ``experiments/`` is a sweep (Chapters 4–6).
"""

from __future__ import annotations

import fnmatch
import json
import os
import shlex
import shutil
import string
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

TOP_KEYS = {"description", "vars", "stage"}
STAGE_KEYS = {"name", "grid"}
GRID_KEYS = {"axes", "job"}
JOB_KEYS = {"name", "args", "axes", "optional", "start_from", "cpus"}


@dataclass
class Job:
    """One command line of the CLI (``argv`` after ``python -m moirl_lite``) and what it writes."""

    name: str
    stage: str
    argv: list[str]
    optional: bool = False
    start_from: str | None = None  # a checkpoint copied into --run-dir before the first try
    cpus: int = 1
    outputs: list[str] = field(default_factory=list)

    def flag(self, name: str) -> str | None:
        return self.argv[self.argv.index(name) + 1] if name in self.argv[:-1] else None

    @property
    def results(self) -> str | None:
        return self.flag("--results")

    def shell(self, python: str = "python") -> str:
        return shlex.join([python, "-m", "moirl_lite", *self.argv])


class SweepError(ValueError):
    """A sweep file that cannot run, named in one line."""


def _fill(template: str, values: dict, where: str) -> str:
    """``template`` with ``{name}`` replaced by ``values``; a variable may itself name others (up to ten levels)."""
    try:
        for _ in range(10):
            filled = string.Formatter().vformat(template, (), values)
            if filled == template:
                break
            template = filled
        return template
    except KeyError as err:
        raise SweepError(f"{where}: unknown variable {{{err.args[0]}}} in {template!r}.") from None
    except (ValueError, IndexError) as err:
        raise SweepError(f"{where}: bad template {template!r} ({err}).") from None


def _check_keys(table, allowed: set, where: str) -> None:
    if not isinstance(table, dict):
        raise SweepError(f"{where}: expected a table, got {type(table).__name__}.")
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise SweepError(f"{where}: unknown key {unknown[0]!r} (allowed: {', '.join(sorted(allowed))}).")


def _axis_rows(axes, values: dict, where: str) -> list[dict]:
    """The product of the axes in order (outer first); the keys of one axis are zipped."""
    if not isinstance(axes, list):
        raise SweepError(f"{where}: 'axes' must be a list of tables, e.g. [{{ seed = [0, 1] }}].")
    rows = [{}]
    for k, axis in enumerate(axes):
        if not isinstance(axis, dict) or not axis:
            raise SweepError(f"{where}: axis {k + 1} must be a non-empty table of lists.")
        columns = {}
        for key, column in axis.items():
            if isinstance(column, str):  # "{prefs}" -> the ';'-separated items of a variable
                column = _fill(column, values | rows[0], where).split(";")
            if not isinstance(column, list) or not column:
                raise SweepError(f"{where}: axis {key!r} must be a non-empty list.")
            columns[key] = column
        lengths = {len(c) for c in columns.values()}
        if len(lengths) > 1:
            raise SweepError(f"{where}: the keys of one axis are zipped and need equal lengths, got "
                             + ", ".join(f"{k}: {len(c)}" for k, c in columns.items()) + ".")
        n = lengths.pop()
        rows = [row | {key: columns[key][i] for key in columns} | {f"{key}_index": i for key in columns}
                for row in rows for i in range(n)]
    return rows


def expand(sweep: dict, source: str = "sweep") -> list[Job]:
    """Every job of a parsed sweep file, in the order a serial run would start them."""
    _check_keys(sweep, TOP_KEYS, source)
    variables = {str(k): str(v) for k, v in sweep.get("vars", {}).items()}
    jobs = []
    for s, stage in enumerate(sweep.get("stage", [])):
        _check_keys(stage, STAGE_KEYS, f"{source}: stage {s + 1}")
        stage_name = str(stage.get("name", f"stage{s + 1}"))
        for g, grid in enumerate(stage.get("grid", [])):
            where = f"{source}: stage {stage_name!r}, grid {g + 1}"
            _check_keys(grid, GRID_KEYS, where)
            for row in _axis_rows(grid.get("axes", []), variables, where):
                for t, template in enumerate(grid.get("job", [])):
                    here = f"{where}, job {template.get('name', t + 1)!r}"
                    _check_keys(template, JOB_KEYS, here)
                    if "name" not in template or "args" not in template:
                        raise SweepError(f"{here}: a job needs 'name' and 'args'.")
                    for inner in _axis_rows(template.get("axes", []), variables | row, here):
                        values = variables | row | inner
                        name = _fill(template["name"], values, here)
                        values["name"] = name
                        start = template.get("start_from")
                        jobs.append(Job(name, stage_name, shlex.split(_fill(template["args"], values, here)),
                                        bool(template.get("optional", False)),
                                        _fill(start, values, here) if start else None, int(template.get("cpus", 1))))
    if not jobs:
        raise SweepError(f"{source}: no jobs (a sweep needs [[stage]] tables with [[stage.grid.job]] templates).")
    return jobs


def load(path) -> list[Job]:
    """Read, expand and check a sweep file; :class:`SweepError` names the first problem, before anything runs."""
    import tomllib

    path = Path(path)
    try:
        sweep = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise SweepError(f"{path}: no such sweep file.") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        raise SweepError(f"{path}: not a readable TOML file ({err}).") from None
    jobs = expand(sweep, str(path))
    check(jobs, str(path))
    return jobs


def check(jobs: list[Job], source: str) -> None:
    """Each command must parse as the CLI would parse it, and no two jobs may write the same file."""
    from .cli import OUTPUTS, parser

    names, written = {}, {}
    for job in jobs:
        if job.name in names:
            raise SweepError(f"{source}: two jobs are named {job.name!r}.")
        names[job.name] = job
        try:
            args = parse_quietly(parser(), job.argv)
        except SweepError as err:
            raise SweepError(f"{source}: job {job.name!r}: {err}") from None
        job.outputs = [v for v in (getattr(args, k, None) for k in (*OUTPUTS, "run_dir")) if v]
        for out in job.outputs:
            key = os.path.normpath(out)
            if key in written:
                raise SweepError(f"{source}: jobs {written[key]!r} and {job.name!r} both write {out}.")
            written[key] = job.name


def parse_quietly(ap, argv: list[str]):
    """``ap.parse_args(argv)``, with argparse's complaint raised as :class:`SweepError` instead of an exit."""
    import contextlib
    import io

    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            return ap.parse_args(argv)
    except SystemExit:
        lines = [ln for ln in err.getvalue().splitlines() if ln.strip()]
        raise SweepError((lines[-1] if lines else "not a valid command line").split("error: ")[-1]) from None


def select(jobs: list[Job], only: str | None) -> list[Job]:
    """Jobs whose name matches the glob ``only`` (any, optional ones included); without it the non-optional ones."""
    if only is None:
        return [j for j in jobs if not j.optional]
    chosen = [j for j in jobs if fnmatch.fnmatchcase(j.name, only)]
    if not chosen:
        raise SweepError(f"--only {only!r} matches no job (names look like {jobs[0].name!r}).")
    return chosen


def planned_config(job: Job, root=".") -> dict | None:
    """The ``config`` a run of this job in ``root`` would record in its results file (train and train-expert),
    else None."""
    import contextlib

    from .cli import parser, planned_train_config

    with contextlib.chdir(root):  # the job's --config is relative to the sweep's root
        return planned_train_config(parse_quietly(parser(), job.argv))


def is_done(job: Job, root: Path) -> bool:
    """Its results file exists, was written by this command line, and with the configuration it would use now."""
    from .provenance import _plain, read_results

    if job.results is None:
        return all((root / o).exists() for o in job.outputs if o != job.flag("--run-dir"))
    path, also = root / job.results, job.flag("--trained-results")
    if not path.exists() or (also and not (root / also).exists()):
        return False
    try:
        written = read_results(path)["provenance"]
    except ValueError:
        return False
    if not same_command(written.get("command", [])[3:], job.argv):
        return False
    config = planned_config(job, root)
    return config is None or same_config(json.loads(json.dumps(_plain(config))), written.get("config") or {})


def same_command(written: list[str], argv: list[str]) -> bool:
    """Whether two command lines mean the same: equal arguments once parsed (flag order does not matter)."""
    from .cli import parser

    if written == argv:
        return True
    try:
        return vars(parse_quietly(parser(), written)) == vars(parse_quietly(parser(), argv))
    except SweepError:  # written by a version of the CLI that had other flags
        return False


def same_config(planned: dict, written: dict) -> bool:
    """Whether a results file's ``config`` is the one a job would use now. A setting added to TrainConfig after
    the file was written is absent from it: it matches when the job uses that setting's default (the behaviour
    the run had); other absent keys (``regime``, ``keep_best``, ...) are recorded facts of later versions. The
    adversarial learners' settings are :class:`~moirl_lite.agents.gail.GAILConfig`'s, with its defaults."""
    from .train_config import ALGOS, TrainConfig

    algo = planned.get("algo", "sac")
    if algo in ALGOS:
        defaults = TrainConfig(algo=algo).to_dict_json()
    else:  # gail, infogail, ess_infogail
        from .agents.gail import GAILConfig

        defaults = json.loads(json.dumps(GAILConfig().to_dict()))
    for key, value in planned.items():
        if key in written:
            if written[key] != value:
                return False
        elif key in defaults and defaults[key] != value:
            return False
    return True


def prepare(job: Job, root: Path) -> None:
    """Parent folders of the outputs, and the checkpoint a continued run starts from."""
    for out in job.outputs:
        target = root / out
        (target if out == job.flag("--run-dir") else target.parent).mkdir(parents=True, exist_ok=True)
    run_dir = job.flag("--run-dir")
    if job.start_from and run_dir and not (root / run_dir / "checkpoint.pt").exists():
        shutil.copy2(root / job.start_from, root / run_dir / "checkpoint.pt")


def run_job(job: Job, root: str, python: str = sys.executable) -> tuple[int, str]:
    """Run one job as a subprocess on one thread; returns its exit code and the last line of its stderr.

    The subprocess dies with the thread that started it (Linux ``PR_SET_PDEATHSIG``), so a killed worker leaves
    no orphan training behind; the rerun resumes from the job's checkpoint.
    """
    root_path = Path(root)
    prepare(job, root_path)
    code = str(Path(__file__).resolve().parents[1])  # this library, wherever the sweep's files live
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "PYTHONPATH": code}
    done = subprocess.run([python, "-m", "moirl_lite", *job.argv], cwd=root, env=env, capture_output=True,
                          text=True, preexec_fn=_die_with_parent)
    lines = [ln for ln in done.stderr.splitlines() if ln.strip()]
    return done.returncode, (lines[-1] if lines else "")


def _die_with_parent() -> None:
    try:
        import ctypes

        ctypes.CDLL(None).prctl(1, 9)  # PR_SET_PDEATHSIG, SIGKILL
    except (OSError, AttributeError):
        pass


@dataclass
class Outcome:
    job: Job
    status: str  # done, skipped, failed
    tries: int = 0
    error: str = ""


def _local(root: Path, workers: int):
    from concurrent.futures import ThreadPoolExecutor

    pool = ThreadPoolExecutor(max_workers=workers)  # each thread only waits on its job's process
    return lambda batch: pool.map(lambda j: run_job(j, str(root)), batch), pool.shutdown


def _ray(root: Path, address: str | None):
    try:
        import ray
    except ImportError:
        raise SweepError("--backend ray needs Ray: pip install -r requirements-ray.txt (or moirl_lite[ray]).") from None
    started = not ray.is_initialized()
    if started:
        ray.init(address=address, include_dashboard=False, log_to_driver=False, configure_logging=False)
    task = ray.remote(run_job)

    def run(batch):
        refs = [task.options(num_cpus=j.cpus, max_retries=0).remote(j, str(root), sys.executable) for j in batch]
        return [_ray_result(ray, ref) for ref in refs]

    return run, (ray.shutdown if started else (lambda: None))


def _ray_result(ray, ref) -> tuple[int, str]:
    try:
        return ray.get(ref)
    except ray.exceptions.RayError as err:  # the worker died (killed, out of memory): the job failed, retry it
        return -9, f"Ray worker lost: {type(err).__name__}"


def run_sweep(jobs: list[Job], root, backend: str = "local", workers: int | None = None, retries: int = 1,
              address: str | None = None, progress: bool = True) -> list[Outcome]:
    """Run ``jobs`` stage by stage; a stage starts when the one before it has finished without a failure.

    Jobs already done are skipped; a failed job is retried ``retries`` times (it resumes from its checkpoint).
    """
    from tqdm import tqdm

    root = Path(root)
    workers = workers or len(os.sched_getaffinity(0))
    if backend == "local":
        run_batch, close = _local(root, workers)
    elif backend == "ray":
        run_batch, close = _ray(root, address)
    else:
        raise SweepError(f"--backend {backend!r}: use local or ray.")
    outcomes, stages = [], list(dict.fromkeys(j.stage for j in jobs))
    bar = tqdm(total=len(jobs), unit="job", disable=not progress)
    try:
        for stage in stages:
            todo = []
            for job in (j for j in jobs if j.stage == stage):
                if is_done(job, root):
                    outcomes.append(Outcome(job, "skipped"))
                    bar.update(1)
                else:
                    todo.append(Outcome(job, "failed"))
            for attempt in range(1 + retries):
                pending = [o for o in todo if o.status == "failed"]
                if not pending:
                    break
                for o, (code, last) in zip(pending, run_batch([o.job for o in pending])):
                    o.tries += 1
                    o.status, o.error = ("done", "") if code == 0 else ("failed", last or f"exit code {code}")
                    if o.status == "done" or attempt == retries:
                        bar.update(1)
            outcomes += todo
            if any(o.status == "failed" for o in todo):
                break  # a later stage needs this one's outputs
    finally:
        bar.close()
        close()
    return outcomes


def summary(outcomes: list[Outcome], jobs: list[Job]) -> str:
    """The table at the end of a run: every job's status, failures with the last line of their error."""
    ran = {o.job.name for o in outcomes}
    rows = [f"{o.status:8s} {o.job.name}" + (f"  (after {o.tries} tries: {o.error})" if o.status == "failed" else "")
            for o in outcomes]
    rows += [f"{'not run':8s} {j.name}  (an earlier stage failed)" for j in jobs if j.name not in ran]
    counts = {s: sum(o.status == s for o in outcomes) for s in ("done", "skipped", "failed")}
    return "\n".join(rows + [", ".join(f"{v} {k}" for k, v in counts.items()) + f", {len(jobs) - len(outcomes)} not run"])


def measured_rates(root: Path) -> dict[tuple[str, str], float]:
    """Environment steps per second of the runs in ``results/`` on this machine's CPU model, per (algo, env_id):
    the median of ``steps / train_wall_time_s`` over finished runs (what a dry run's estimate uses)."""
    from .provenance import cpu_model

    here, rates = cpu_model(), {}
    for path in sorted((root / "results").rglob("*.json")):
        try:
            data = json.loads(path.read_text())
            config, wall = data["provenance"]["config"], data["results"]["train_wall_time_s"]
            model = data["provenance"]["machine"].get("cpu_model", here)  # files before cpu_model: this team's machine
            if model == here and wall > 0 and not data["results"].get("resumed_from"):
                rates.setdefault((config["algo"], config["env_id"]), []).append(config["steps"] / wall)
        except (OSError, ValueError, KeyError, TypeError, AttributeError):
            continue
    return {key: sorted(v)[len(v) // 2] for key, v in rates.items()}


def estimate_hours(jobs: list[Job], root: Path) -> tuple[float, list[str]]:
    """Core-hours of the training jobs at this machine's measured speed, and the (algo, env) pairs without one.

    A pair never run here falls back to the same learner's median speed over every environment."""
    rates = measured_rates(root)
    by_algo = {}
    for (algo, _), rate in rates.items():
        by_algo.setdefault(algo, []).append(rate)
    hours, unknown = 0.0, set()
    for job in jobs:
        config = planned_config(job, root)
        if config is None:
            continue
        key = (config["algo"], config["env_id"])
        rate = rates.get(key) or (sorted(by_algo[key[0]])[len(by_algo[key[0]]) // 2] if key[0] in by_algo else None)
        if key not in rates:
            unknown.add(f"{key[0]} on {key[1]}" + ("" if rate else " (no measured speed at all: not counted)"))
        if rate:
            hours += job.cpus * config["steps"] / rate / 3600
    return hours, sorted(unknown)


def main(args) -> int:
    """``python -m moirl_lite sweep FILE``: check everything, then run (or list, with ``--dry-run``)."""
    from .config import project_root

    for flag, value, low in (("--jobs", args.jobs, 1), ("--retries", args.retries, 0)):
        if value is not None and value < low:
            raise SweepError(f"{flag} {value}: must be at least {low}.")
    root = project_root()
    every = load(args.file)
    jobs = select(every, args.only)
    if args.dry_run:
        for job in jobs:
            print(f"{'done' if is_done(job, root) else 'to run':7s} {job.name}: {job.shell()}")
        todo = [j for j in jobs if not is_done(j, root)]
        hours, unknown = estimate_hours(jobs, root)
        print(f"{len(jobs)} jobs ({len(todo)} to run) in {len(set(j.stage for j in jobs))} stages; about {hours:.1f} "
              f"core-hours of training for all, {estimate_hours(todo, root)[0]:.1f} for those to run, at this "
              "machine's measured speed")
        if unknown:
            print("  never run here, estimated from the same learner on other tasks: " + "; ".join(unknown))
        return 0
    outcomes = run_sweep(jobs, root, args.backend, args.jobs, args.retries, args.address)
    print(summary(outcomes, jobs))
    return 0 if all(o.status != "failed" for o in outcomes) and len(outcomes) == len(jobs) else 1
