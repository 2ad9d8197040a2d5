"""Every exercise in the book, both ways: its check fails on the stub and passes on the reference.

Exercises are found by cell tags (see moirl_lite.exercises): ``exercise-stub``, ``exercise-solution`` and
``exercise-check``, all three with ``exercise:<name>``. Each cell must be self-contained (its own imports).
"""

import json
import os
import pathlib

import numpy as np
import pytest

from moirl_lite import exercises

ROOT = pathlib.Path(__file__).resolve().parents[1]
ROLES = ("exercise-stub", "exercise-solution", "exercise-check")


def collect_exercises():
    found = {}
    for path in sorted((ROOT / "book").rglob("*.ipynb")):
        for cell in json.loads(path.read_text())["cells"]:
            tags = cell.get("metadata", {}).get("tags", [])
            names = [t.split(":", 1)[1] for t in tags if t.startswith("exercise:")]
            roles = [t for t in tags if t in ROLES]
            if names or roles:
                assert len(names) == 1 and len(roles) == 1, f"{path.name}: exercise cell with tags {tags}"
                key = (path.name, names[0])
                assert roles[0] not in found.setdefault(key, {}), f"{key}: two cells tagged {roles[0]}"
                found[key][roles[0]] = "".join(cell["source"])
    return found


EXERCISES = collect_exercises()


def test_book_has_exercises_and_each_is_complete():
    assert len(EXERCISES) >= 2
    for key, cells in EXERCISES.items():
        assert set(cells) == set(ROLES), f"{key} lacks {set(ROLES) - set(cells)}"
        assert "NotImplementedError" in cells["exercise-stub"], f"{key}: the stub must raise NotImplementedError"


@pytest.mark.parametrize("key", sorted(EXERCISES), ids=lambda k: f"{k[0]}:{k[1]}")
def test_check_fails_on_the_stub(key):
    namespace = {}
    exec(EXERCISES[key]["exercise-stub"], namespace)
    with pytest.raises((NotImplementedError, AssertionError)):
        exec(EXERCISES[key]["exercise-check"], namespace)


@pytest.mark.parametrize("key", sorted(EXERCISES), ids=lambda k: f"{k[0]}:{k[1]}")
def test_check_passes_on_the_reference(key):
    namespace = {}
    exec(EXERCISES[key]["exercise-stub"], namespace)
    exec(EXERCISES[key]["exercise-solution"], namespace)
    exec(EXERCISES[key]["exercise-check"], namespace)


# The checks must also reject plausible wrong answers, not only stubs.


def test_interval_check_rejects_a_neighbour_only_answer():
    def only_neighbours(front, i):  # a common mistake: compare with adjacent points only
        lo, hi = 0.0, 1.0
        for j in (i - 1, i + 1):
            if 0 <= j < len(front):
                d1, d2 = np.asarray(front[i]) - np.asarray(front[j])
                bound = -d2 / (d1 - d2)
                lo, hi = (max(lo, bound), hi) if d1 > d2 else (lo, min(hi, bound))
        return (lo, hi)

    with pytest.raises(AssertionError):
        exercises.check_optimality_interval(only_neighbours)


def test_hypervolume_check_rejects_counting_dominated_points_twice():
    def sum_of_boxes(points, ref):
        points = np.asarray(points)[np.all(np.asarray(points) > ref, axis=1)]
        return float(np.sum(np.prod(points - ref, axis=1)))

    with pytest.raises(AssertionError):
        exercises.check_hypervolume_2d(sum_of_boxes)


def test_inverse_bellman_check_rejects_ignoring_terminal_states():
    from moirl_lite.tabular.soft_rl import soft_value

    def forgets_terminals(mdp, Q, pi, alpha):
        V = np.sum(pi * (Q - alpha * np.log(pi)), axis=1)  # no V = 0 at terminal states
        return Q - mdp.gamma * (mdp.P @ V)

    def right(mdp, Q, pi, alpha):
        return Q - mdp.gamma * (mdp.P @ soft_value(mdp, Q, pi, alpha))

    with pytest.raises(AssertionError):
        exercises.check_inverse_soft_bellman(forgets_terminals)
    exercises.check_inverse_soft_bellman(right)


def test_admm_check_rejects_forgetting_the_box_or_the_regularizer():
    with pytest.raises(AssertionError):
        exercises.check_admm_reward_update(lambda c, v, rho, lam, low, high: (c + rho * v) / (lam + rho))
    with pytest.raises(AssertionError):
        exercises.check_admm_reward_update(lambda c, v, rho, lam, low, high: np.clip(c / rho + v, low, high))


def test_treasure_check_rejects_the_undiscounted_answer():
    from moirl_lite.envs import target_treasure

    def ignores_discount(dst, omega):
        from moirl_lite.envs import make_dst
        return target_treasure(make_dst(dst.map_name, 1.0), omega) if omega[0] not in (0.5,) else (1, 0)

    with pytest.raises(AssertionError):
        exercises.check_reached_treasure(ignores_discount, n_trials=60)


def test_batch_bellman_check_rejects_bootstrapping_from_terminal_states():
    with pytest.raises(AssertionError, match="Terminal rows"):
        exercises.check_batch_inverse_bellman(lambda q, v, done, gamma: q - gamma * v)
    exercises.check_batch_inverse_bellman(lambda q, v, done, gamma: q - gamma * (1 - done)[None, :, None] * v)


def test_consensus_check_rejects_a_squared_norm_and_a_sum_over_rows():
    def squared(rewards, own):
        r_own = rewards[own, np.arange(rewards.shape[1])]
        return ((r_own[None] - rewards) ** 2).sum(-1).sum(0).mean()

    def summed(rewards, own):
        r_own = rewards[own, np.arange(rewards.shape[1])]
        return np.linalg.norm(r_own[None] - rewards, axis=-1).sum()

    for wrong in (squared, summed):
        with pytest.raises(AssertionError):
            exercises.check_consensus_penalty(wrong)


def test_walker_check_rejects_gymnasiums_weighted_cost_and_a_single_healthy_bonus():
    def weighted(vx, a, healthy):  # gymnasium's 1e-3 weight kept
        return np.array([vx, -1e-3 * np.sum(a**2)]) + healthy

    def velocity_only(vx, a, healthy):  # healthy added to the velocity objective only
        return np.array([vx + healthy, -np.sum(a**2)])

    for wrong in (weighted, velocity_only):
        with pytest.raises(AssertionError):
            exercises.check_walker_reward(wrong)


def test_iqm_check_rejects_the_median_and_the_plain_mean():
    with pytest.raises(AssertionError):
        exercises.check_iqm(np.median)
    with pytest.raises(AssertionError):
        exercises.check_iqm(np.mean)


def test_student_edition_removes_every_solution_and_keeps_every_check(tmp_path):
    from moirl_lite.student import main

    out = tmp_path / "student"
    assert main([str(ROOT / "book"), str(out)]) == 0
    for path in sorted((ROOT / "book").rglob("*.ipynb")):
        book = json.loads(path.read_text())["cells"]
        student = json.loads((out / path.name).read_text())["cells"]
        tags = lambda cells, role: [c for c in cells if role in c.get("metadata", {}).get("tags", [])]
        assert tags(student, "exercise-solution") == []
        assert len(tags(student, "exercise-stub")) == len(tags(book, "exercise-stub"))
        assert len(tags(student, "exercise-check")) == len(tags(book, "exercise-check"))
        assert all("raises-exception" in c["metadata"]["tags"] for c in tags(student, "exercise-check"))
        text = json.dumps(student)
        stubs = "".join("".join(c["source"]) for c in tags(book, "exercise-stub"))
        for solution in tags(book, "exercise-solution"):  # no line of a reference leaks, unless a stub has it too
            body = [ln for ln in "".join(solution["source"]).splitlines() if len(ln.strip()) > 30 and ln not in stubs]
            assert body and not any(json.dumps(ln)[1:-1] in text for ln in body), f"{path.name}: a solution leaked"
    assert (out / "00_how_to_use.md").exists()
    assert main([str(ROOT / "book"), str(ROOT / "book" / "student")]) == 2  # never into the book itself
    assert not (ROOT / "book" / "student").exists()


def test_no_chapter_uses_an_exercise_outside_its_own_cells():
    """The student edition runs to the end with the stubs: nothing else calls an exercise's function."""
    for path in sorted((ROOT / "book").glob("*.ipynb")):
        cells = json.loads(path.read_text())["cells"]
        names = set()
        for c in cells:
            if "exercise-stub" in c.get("metadata", {}).get("tags", []):
                names |= {ln.split("(")[0][4:] for ln in "".join(c["source"]).splitlines() if ln.startswith("def ")}
        for c in cells:
            tags = c.get("metadata", {}).get("tags", [])
            if c["cell_type"] == "code" and not any(t.startswith("exercise") for t in tags):
                used = {n for n in names if f"{n}(" in "".join(c["source"])}
                assert not used, f"{path.name}: a cell outside the exercise uses {used}"


def test_a_student_chapter_runs_with_its_stubs_and_each_check_says_one_line(tmp_path):
    """Chapter 1 of the student edition, executed as a student would first run it: the chapter reaches its end,
    and under every check there is one line, ``✗ name: not answered yet…``, not a traceback."""
    import nbformat
    from nbclient import NotebookClient

    from moirl_lite.student import main

    assert main([str(ROOT / "book"), str(tmp_path)]) == 0
    notebook = nbformat.read(tmp_path / "01_momdp.ipynb", as_version=4)
    NotebookClient(notebook, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}},
                   env={**os.environ, "MOIRL_FAST": "1"}).execute()
    checks = [c for c in notebook.cells if "exercise-check" in c.metadata.get("tags", [])]
    assert len(checks) >= 2
    for cell in checks:
        errors = [o for o in cell.outputs if o.output_type == "error"]
        assert len(errors) == 1 and errors[0].ename == "ExerciseFailed", cell.outputs
        assert len(errors[0].traceback) == 1 and "not answered yet" in errors[0].traceback[0]
        assert errors[0].traceback[0].startswith("✗ ")
    last = [c for c in notebook.cells if c.cell_type == "code"][-1]
    assert not [o for o in last.outputs if o.output_type == "error"]  # the chapter ran to its end


def test_a_wrong_answer_is_one_line_naming_the_first_wrong_input():
    with pytest.raises(exercises.ExerciseFailed) as failed:
        exercises.check_iqm(np.median)
    assert failed.value._render_traceback_() == [str(failed.value)]
    assert str(failed.value).startswith("✗ interquartile mean: Trial ") and "\n" not in str(failed.value)


def test_kept_network_check_rejects_the_best_network_and_ties_counted_twice():
    from scipy.stats import binom

    def ties_for_all(q, k):  # every network that reaches the maximum counts as kept
        s = np.arange(k + 1)
        pmf, cdf = binom.pmf(s[None], k, q[:, None]), binom.cdf(s[None], k, q[:, None])
        kept = [(pmf[i] * np.prod(np.delete(cdf, i, 0), 0)).sum() for i in range(len(q))]
        return float(np.dot(kept, q))

    for wrong in (lambda q, k: float(np.max(q)), ties_for_all):
        with pytest.raises(AssertionError):
            exercises.check_kept_success_rate(wrong)


def test_kept_success_rate_known_answers():
    from moirl_lite.metrics import kept_success_rate

    assert kept_success_rate([0.3, 0.3, 0.3], 4) == pytest.approx(0.3)  # equal networks: any is as good
    assert kept_success_rate([1.0, 0.2], 3) == pytest.approx(1.0)  # the first always-finisher is never beaten
    assert kept_success_rate([0.0, 1.0], 1) == pytest.approx(1.0)
    # one episode each, q = (0.5, 1): the first is kept only when it finishes (ties go to it): 0.5·0.5 + 0.5·1
    assert kept_success_rate([0.5, 1.0], 1) == pytest.approx(0.75)
    with pytest.raises(ValueError, match="probabilities"):
        kept_success_rate([1.2], 3)
    with pytest.raises(ValueError, match="episodes"):
        kept_success_rate([0.5], 0)


def test_expert_returns_check_rejects_pooling_an_experts_steps():
    def pooled(rewards, episode, expert, n_experts):  # a common mistake: the mean over expert k's steps
        rewards, step_expert = np.asarray(rewards), np.asarray(expert)[episode]
        return np.stack([rewards[:, step_expert == k].mean(1) for k in range(n_experts)], 1)

    with pytest.raises(AssertionError):
        exercises.check_expert_returns(pooled)
