"""moirl_lite.report on small results files: Table 5's cells and rows, IQ-Learn's merged files, ablations."""

import numpy as np
import pytest

from moirl_lite import report
from moirl_lite.provenance import write_results

PREFS = [[0.9, 0.1], [0.5, 0.5], [0.1, 0.9]]


def fake_run(root, name, normalized, length=1000, expert=1.0):
    test = {"normalized_return": normalized, "vector_return": [[1.0, 2.0]] * len(normalized),
            "length": [length] * len(normalized), "expert_score": [expert] * len(normalized)}
    write_results(root / "results/mujoco/walker" / f"{name}.json", {"test": test}, {"command": [], "config": {}})


@pytest.fixture
def root(tmp_path):
    for seed, values in enumerate([[1.0, 0.8, 0.0], [0.8, 0.6, 0.2]]):
        fake_run(tmp_path, f"moiq_beta5_seed{seed}", values)
        for j in range(3):
            fake_run(tmp_path, f"iq_pref{j}_seed{seed}", [0.5 + 0.1 * j + 0.1 * seed])
    return tmp_path


def test_paper_tables_have_one_cell_per_training_preference_of_each_robot():
    from moirl_lite.envs import LOCOMOTION

    for task, (_, _, prefs) in LOCOMOTION.items():
        assert {len(row) for row in report.PAPER_TABLE5[task].values()} == {len(prefs)}, task
        assert len(report.PAPER_TABLE2[task]) == len(prefs) and len(report.PAPER_TABLE1[task]) == 2, task
    assert sorted(report.PAPER_TABLE6) == ["ant", "halfcheetah", "hopper", "walker"]  # Table 6: 2-D tasks and Hopper


def test_cells_are_mean_and_population_std_over_seeds():
    values = np.array([[1.0, 0.8, 0.0], [0.8, 0.6, 0.2]])
    assert report.cell(values, 0) == "0.90 ± 0.10" and report.cell(values[:1], 2) == "0.00"
    assert report.per_pref(values) == "0.90, 0.70, 0.10"


def test_iq_files_merge_into_one_run_per_seed(root):
    runs = report.iq_runs("mujoco/walker", 3, root)
    assert len(runs) == 2
    np.testing.assert_allclose(report.normalized(runs), [[0.5, 0.6, 0.7], [0.6, 0.7, 0.8]])
    assert report.iq_runs("mujoco/hopper", 3, root) is None  # nothing has run there
    assert report.single_preference_runs("mujoco/walker", "gail", 3, root) is None
    for j in range(3):  # GAIL's files follow the same pattern; only the first seed has run
        fake_run(root, f"gail_pref{j}_seed0", [0.2 * j])
    np.testing.assert_allclose(report.normalized(report.single_preference_runs("mujoco/walker", "gail", 3, root)),
                               [[0.0, 0.2, 0.4]])


def test_gail_cells_fill_in_one_preference_at_a_time(root):
    assert report.single_preference_scores("mujoco/walker", "gail", 3, root) is None
    fake_run(root, "gail_pref0_seed0", [1.06])
    fake_run(root, "gail_pref0_seed2", [0.96])  # seed 2 of preference 0 before seed 0 of the others
    fake_run(root, "gail_pref1_seed0", [0.5])
    scores = report.single_preference_scores("mujoco/walker", "gail", 3, root)
    np.testing.assert_allclose(scores, [[1.06, 0.5, np.nan], [0.96, np.nan, np.nan]])
    assert report.cell(scores, 0) == "1.01 ± 0.05" and report.cell(scores, 1) == "0.50"
    assert report.cell(scores, 2) == "not run"
    row = report.table5("walker", PREFS, {"GAIL": scores}, {"GAIL": "GAIL"}).splitlines()[2]
    assert row == "| GAIL | 2 / 1 / 0 | 1.01 ± 0.05 | 0.36 | 0.50 | 0.53 | not run | 0.96 |", row
    assert "| GAIL |" not in report.iqm_table({"walker": {"GAIL": scores}})  # no seed has every preference
    scores[0, 2] = 0.7  # seed 0 complete: it alone enters the IQM
    assert "| Mo-Walker | GAIL | 1 × 3 | 0.75 | – (one run) | 0.75 |" in report.iqm_table({"walker": {"GAIL": scores}})


def test_per_preference_files_merge_by_seed_not_by_order(root):
    (root / "results/mujoco/walker/iq_pref2_seed0.json").unlink()  # seed 0 of one preference is being rerun
    runs = report.iq_runs("mujoco/walker", 3, root)
    np.testing.assert_allclose(report.normalized(runs), [[0.6, 0.7, 0.8]])  # seed 1 alone, not seed 0 with 1


def test_runs_scored_against_retrained_experts_are_told_apart(root):
    fake_run(root, "moiq_beta5_seed2", [0.9, 0.9, 0.9], expert=2.0)  # imitated a retrained expert
    moiq = report.read_runs("mujoco/walker/moiq_beta5_seed*.json", root)
    assert report.imitates(moiq, [1.0, 1.0, 1.0]) == [True, True, False]
    assert report.imitates(moiq, [1.0, 1.0, 2.0]) == [False, False, False]
    iq = report.iq_runs("mujoco/walker", 3, root)  # merged per-preference files keep their expert scores
    assert report.imitates(iq, [1.0, 1.0, 1.0]) == [True, True]


def test_table5_puts_ours_beside_the_paper_and_marks_what_has_not_run(root):
    moiq = report.normalized(report.read_runs("mujoco/walker/moiq_beta5_seed*.json", root))
    text = report.table5("walker", PREFS, {"MOIQ (β = 5)": moiq, "BC": None}, {"MOIQ (β = 5)": "MOIQ"})
    lines = text.splitlines()
    assert lines[0].startswith("| Mo-Walker | seeds | [0.9, 0.1] ours | [0.9, 0.1] paper")
    assert lines[2] == "| MOIQ (β = 5) | 2 | 0.90 ± 0.10 | 0.99 | 0.70 ± 0.10 | 0.79 | 0.10 ± 0.10 | 0.85 |"
    assert lines[3] == "| BC | 0 | not run | – | not run | – | not run | – |"
    assert "| GAIL (paper only) | – | – | 0.36 |" in text and "| IQ (paper only)" in text  # unmapped paper rows


def test_ablation_table_has_one_row_per_change_with_its_seeds(root):
    runs = {"today's MOIQ": report.maybe_runs("mujoco/walker/moiq_beta5_seed*.json", root),
            "value loss": report.maybe_runs("mujoco/walker/ablation/value_seed*.json", root)}
    lines = report.ablation_table("walker", PREFS, runs).splitlines()
    assert lines[2] == "| today's MOIQ | 2 | 0.90 ± 0.10 | 0.70 ± 0.10 | 0.10 ± 0.10 | 0.57 |"
    assert lines[3] == "| value loss | 0 | not run | not run | not run | – |"


def test_learning_curves_use_the_tests_random_and_expert_scores():
    run = {"results": {"test": {"random_score": [0.0, 10.0], "expert_score": [100.0, 20.0]},
                       "history": [{"step": 5, "scalar_return": [50.0, 15.0]}, {"step": 10, "scalar_return": [100.0, 20.0]}]}}
    steps, values = report.learning_curve(run)
    assert steps.tolist() == [5, 10] and values.tolist() == [[0.5, 0.5], [1.0, 1.0]]
    short = {"results": {**run["results"], "history": run["results"]["history"][:1]}}
    steps, mean = report.mean_curve([run, short])
    assert steps.tolist() == [5] and mean.tolist() == [0.5]


def test_method_table_rows_with_and_without_the_papers_cell():
    rows = {"MOIQ": np.array([[1.0, 0.8, 0.0], [0.8, 0.6, 0.2]]), "BC": None}
    lines = report.method_table(rows, PREFS, paper={"MOIQ": "1.0 / 1.0 / 1.0"}).splitlines()
    assert lines[0] == "| method | seeds | [0.9, 0.1] | [0.5, 0.5] | [0.1, 0.9] | paper |"
    assert lines[1] == "|---|---|---|---|---|---|"
    assert lines[2] == "| MOIQ | 2 | 0.90 ± 0.10 | 0.70 ± 0.10 | 0.10 ± 0.10 | 1.0 / 1.0 / 1.0 |"
    assert lines[3] == "| BC | 0 | not run | not run | not run | — |"
    assert report.method_table(rows, PREFS).splitlines()[2].endswith("| 0.10 ± 0.10 |")


def test_transfer_table_is_mean_and_std_of_hv_and_eum():
    sweeps = {"MOIQ": [{"hv": 10.0, "eum": 1.0}, {"hv": 20.0, "eum": 3.0}], "BC": None,
              "one": [{"hv": 5.0, "eum": 0.5}]}
    lines = report.transfer_table(sweeps, extra=("treasures", {"MOIQ": "{0.7}"})).splitlines()
    assert lines[0] == "| method | seeds | HV | EUM | treasures |"
    assert lines[2] == "| MOIQ | 2 | 15.0 ± 5.0 | 2.00 ± 1.00 | {0.7} |"
    assert lines[3] == "| BC | 0 | not run | not run | – |"
    assert lines[4] == "| one | 1 | 5.0 | 0.50 | – |"  # one seed has no spread


def test_evaluation_swing_is_the_mean_move_between_checks_after_the_start():
    history = [{"step": k * 5000, "scalar_return": [v, 2 * v]} for k, v in enumerate([9.0, 0.0, 1.0, 0.0, 0.5])]
    run = {"results": {"history": history, "test": {"random_score": [0.0, 0.0], "expert_score": [1.0, 2.0]}}}
    assert report.evaluation_swing(run, after=0) == pytest.approx((1 + 1 + 0.5) / 3)  # the step-0 jump is left out
    assert report.evaluation_swing(run, after=10_000) == pytest.approx(0.5)
    history[3]["scalar_return"] = [1.0, 0.0]  # the preferences move apart: their mean does not move
    assert report.evaluation_swing(run, after=10_000, of_mean=True) == pytest.approx(0.0)
    assert report.periodic_mean(run, after=10_000) == pytest.approx((1.0 + 0.0 + 0.5 + 0.5) / 4)  # steps 15 k, 20 k
    chosen = {"results": {"selection": {"candidates": [{"periodic": 0.9, "validation": 0.7},
                                                       {"periodic": 0.5, "validation": 0.6}]}}}
    assert report.rescoring_gap([chosen, {"results": {}}]) == pytest.approx(0.15)
    assert report.rescoring_gap([{"results": {}}]) is None


def test_periodic_by_part_averages_the_checks_of_each_span_of_the_run():
    values = [0.0, 0.2, 0.4, 0.6, 0.9, 0.9]  # checks at 5 k ... 30 k: spans (0, 10 k], (10 k, 20 k], (20 k, 30 k]
    history = [{"step": 5000 * (k + 1), "scalar_return": [v, 2 * v]} for k, v in enumerate(values)]
    run = {"results": {"history": history, "test": {"random_score": [0.0, 0.0], "expert_score": [1.0, 2.0]}}}
    assert report.periodic_by_part(run) == pytest.approx([0.1, 0.5, 0.9])
    assert report.periodic_by_part(run, parts=2) == pytest.approx([0.2, 0.8])
    history[0]["scalar_return"] = [0.0, 0.4]  # the second preference alone moves at the first check
    np.testing.assert_allclose(report.periodic_by_part(run, per_preference=True), [[0.1, 0.2], [0.5, 0.5], [0.9, 0.9]])
    with pytest.raises(ValueError, match="cannot fill 7 spans"):
        report.periodic_by_part(run, parts=7)


def test_averaged_actor_effect_compares_two_actors_of_one_training_only():
    test = {"random_score": [0.0], "expert_score": [1.0]}
    run = lambda values, held: {"results": {
        "history": [{"step": 30_000 + 5000 * k, "scalar_return": [v]} for k, v in enumerate(values)],
        "test": dict(test, normalized_return=[held]), "losses": [[1000, {"critic_loss": 1.0}]]}}
    plain, averaged = run([0.0, 1.0, 0.0], 0.5), run([0.25, 0.75, 0.25], 0.75)
    effect = report.averaged_actor_effect(plain, averaged)
    assert effect["swing"] == pytest.approx([1.0, 0.5]) and effect["cut"] == pytest.approx(0.5)
    np.testing.assert_allclose(effect["held_out"], [[0.5], [0.75]])
    averaged["results"]["losses"] = [[1000, {"critic_loss": 2.0}]]  # trained otherwise
    with pytest.raises(ValueError, match="not one training"):
        report.averaged_actor_effect(plain, averaged)


def sweep_run(seed, hv, eum, normalized):
    return {"provenance": {"seed": seed},
            "results": {"sweep": {"hv": hv, "eum": eum}, "test": {"normalized_return": normalized}}}


def test_beta_pairs_match_seeds_and_compare_ratios_with_the_paper():
    runs5 = [sweep_run(0, 4e6, 100.0, [1.0, 0.9]), sweep_run(1, 2e6, 50.0, [0.8, 0.7])]
    runs0 = [sweep_run(1, 3e6, 25.0, [0.5, 0.6]), sweep_run(2, 9e6, 10.0, [0.1, 0.1])]
    pairs = report.beta_pairs("hopper", runs5, runs0)
    assert pairs["seeds"] == 1 and pairs["hv_wins"] == 0  # only seed 1 has both
    assert np.isclose(pairs["hv"], 1.5) and np.isclose(pairs["eum"], 0.5)
    assert np.isclose(pairs["paper_hv"], 1129.97 / 1772.06)
    np.testing.assert_allclose([pairs["test5"], pairs["test0"]], [[0.8, 0.7], [0.5, 0.6]])
    assert pairs["rows"].splitlines()[2] == "| Mo-Hopper | 1 | 2.0 | 3.0 | 50 | 25 | 0.80, 0.70 | 0.50, 0.60 |"
    assert "keeps 1.50 of the HV" in pairs["worst"]
    assert report.beta_pairs("hopper", runs5, None) is None
    assert report.beta_verdict("hopper", pairs) == (
        "on Mo-Hopper (1 seed) the transfer HV with consensus is not higher than without (β = 0 keeps 1.50 of it, "
        "EUM 0.50; paper: 0.64), and the held-out return is 0.80, 0.70 with it against 0.50, 0.60 without "
        "(+0.20 on average)")
    assert report.beta_verdict("walker", None) == "on Mo-Walker it has not run yet"
    assert "| Mo-Hopper | 1 | 0 of 1 | 1.50 | 0.64 | 0.50 | 0.83 |" in report.beta_summary({"hopper": pairs})


def test_beta_pairs_of_another_penalty_name_it_and_keep_the_papers_beta_5_ratio():
    runs1, runs0 = [sweep_run(1, 2e6, 50.0, [0.8, 0.7])], [sweep_run(1, 3e6, 25.0, [0.5, 0.6])]
    pairs = report.beta_pairs("hopper", runs1, runs0, beta=1)
    assert pairs["rows"].splitlines()[0].startswith("| task | seed | HV β = 1 (10⁶) | HV β = 0 (10⁶) | EUM β = 1 |")
    assert np.isclose(pairs["paper_hv"], 1129.97 / 1772.06)  # Table 6 has β = 5 only
    said = report.beta_verdict("hopper", pairs)
    assert said.startswith("on Mo-Hopper (1 seed, β = 1) the transfer HV") and "; paper, β = 5: 0.64)" in said
    summary = report.beta_summary({"hopper": pairs}).splitlines()
    assert summary[0].startswith("| task | paired seeds | β = 1 has the higher HV | HV ratio β=0/β=1, ours |")
    assert summary[2] == "| Mo-Hopper | 1 | 0 of 1 | 1.50 | 0.64 | 0.50 | 0.83 |"


def test_swept_runs_attach_each_transfer_file_to_the_run_of_its_seed(root):
    folder = root / "results/mujoco/walker/a7"
    for seed, hv in ((0, 5e6), (2, 7e6)):  # seed 1 trained but has no sweep yet; seed 2's sweep has no run
        write_results(folder / f"transfer_moiq_beta5_seed{seed}.json", {"sweep": {"hv": hv, "eum": 1.0}},
                      {"command": [], "config": {}})
    for seed in (0, 1):
        write_results(folder / f"moiq_beta5_seed{seed}.json", {"test": {"normalized_return": [0.5]}},
                      {"command": [], "config": {}, "seed": seed})
    runs = report.swept_runs("mujoco/walker/a7", "moiq_beta5", root)
    assert [r["provenance"]["seed"] for r in runs] == [0]
    assert runs[0]["results"]["sweep"]["hv"] == 5e6 and runs[0]["results"]["test"]["normalized_return"] == [0.5]
    assert report.read_runs("mujoco/walker/a7/moiq_beta5_seed0.json", root)[0]["results"].keys() == {"test"}
    assert report.swept_runs("mujoco/walker/a7", "moiq_beta0", root) is None


def pa_run(seed, nmi, ent, best, final, accuracy=0.9):
    return {"provenance": {"seed": seed},
            "results": {"disentanglement": {"nmi": nmi, "ent": ent}, "trajectories": 30, "annotated": 3,
                        "best": {"normalized_return": best}, "final": {"normalized_return": final},
                        "history": [{"posterior_accuracy": 0.5}, {"posterior_accuracy": accuracy}]}}


def test_regime_and_annotation_tables_of_moiq_pa():
    runs = [pa_run(0, 1.0, 0.0, [1.0, 1.0], [1.0, 0.5]), pa_run(1, 0.8, 0.2, [0.8, 1.0], [0.3, 1.0], 0.7)]
    assert report.nmi_ent(runs) == "0.90 ± 0.10 / 0.10 ± 0.10" and report.nmi_ent(None) == "—"
    prefs = [[0.9, 0.1], [0.1, 0.9]]
    lines = report.regime_table({"low": runs}, prefs, paper={"low": "1.0 ± 0"}).splitlines()
    assert lines[0] == ("| regime | seeds | NMI / ENT, mean action | NMI / ENT, sampled | [0.9, 0.1] | [0.1, 0.9] | "
                        "final network (worst pref.) | paper |")
    assert lines[1].count("---") == 8
    assert lines[2] == "| low | 2 | — | 0.90 ± 0.10 / 0.10 ± 0.10 | 0.90 ± 0.10 | 1.00 ± 0.00 | 0.40 ± 0.10 | 1.0 ± 0 |"
    lines = report.annotation_table({"1 %": runs}, prefs).splitlines()
    assert lines[2] == "| 1 % | 2 | 30 (3) | 0.90 ± 0.10 | 1.00 ± 0.00 | 0.80 |"


def test_iqm_rows_skip_what_has_not_run_and_give_one_run_no_interval():
    values = np.array([[0.0, 1.0, 2.0, 3.0], [4.0, 5.0, 6.0, 7.0]])  # IQM of 0..7: the middle four, 3.5
    lines = report.iqm_table({"hopper": {"MOIQ": values, "BC": None, "one": values[:1]}}, reps=200).splitlines()
    assert len(lines) == 4
    assert lines[2].startswith("| Mo-Hopper | MOIQ | 2 × 4 | 3.50 | [") and lines[2].endswith("| 3.50 |")
    assert lines[3] == "| Mo-Hopper | one | 1 × 4 | 1.50 | – (one run) | 1.50 |"


def test_loss_table_reads_the_first_and_last_logged_updates():
    parts = lambda v, a, c, x, k: {"value_term": v, "actor_loss": a, "critic_loss": c, "chi2": x, "consensus": k}
    log = [[5000, parts(0.25, -20.0, 1.5, 0.5, 1.0)], [10000, parts(1.0, -50.0, 3.0, 1.0, 2.0)],
           [20000, parts(4.5, -390.4, 69.3, 40.06, 12.34)]]
    run = {"results": {"losses": log}}
    lines = report.loss_table({"v0": run, "value": None}).splitlines()
    assert lines[2] == "| v0 | 0.25 → 4.50 | -390 | 69 | 40.1 | 12.3 |"
    assert lines[3] == "| value | not run | – | – | – | – |"
    steps, consensus = report.loss_curve(run, "consensus")
    np.testing.assert_allclose(steps, [5000, 10000, 20000])
    np.testing.assert_allclose(consensus, [1.0, 2.0, 12.34])


def test_best_within_reads_the_learning_curve_up_to_a_budget(tmp_path):
    for j in range(2):
        history = [{"step": k * 1000, "scalar_return": [10.0 * k + j]} for k in (1, 2, 3)]
        test = {"random_score": [0.0], "expert_score": [40.0], "normalized_return": [0.0]}
        write_results(tmp_path / f"results/x/iq_pref{j}_seed0.json", {"history": history, "test": test},
                      {"command": [], "config": {}})
    np.testing.assert_allclose(report.best_within("x", "iq", 2, 2000, tmp_path), [[0.5, 21 / 40]])
    np.testing.assert_allclose(report.best_within("x", "iq", 2, 10_000, tmp_path), [[0.75, 31 / 40]])
    assert report.best_within("x", "gail", 2, 2000, tmp_path) is None
    with pytest.raises(ValueError, match="no evaluation at or before step 500"):
        report.best_within("x", "iq", 2, 500, tmp_path)



def test_latent_code_table_reads_both_protocols_and_says_what_has_not_run():
    def run(mean_nmi, sampled_nmi, test):
        blocks = {"mean action": {"nmi": mean_nmi, "ent": 0.0}, "sampled": {"nmi": sampled_nmi, "ent": 0.5}}
        return {"results": {"disentanglement": blocks, "test": {"normalized_return": test}}}

    runs = [run(0.0, 0.2, [1.0, 0.0]), run(1.0, 0.4, [0.5, 0.0])]
    lines = report.latent_code_table({"InfoGAIL": runs, "Ess-InfoGAIL": None}, [[0.9, 0.1], [0.1, 0.9]],
                                     {"InfoGAIL": "0.73 ± 0"}).splitlines()
    assert lines[0].startswith("| method | seeds | NMI / ENT, mean action | NMI / ENT, sampled | [0.9, 0.1] |")
    assert lines[2] == ("| InfoGAIL | 2 | 0.50 ± 0.50 / 0.00 ± 0.00 | 0.30 ± 0.10 / 0.50 ± 0.00 | 0.75 ± 0.25 | "
                        "0.00 ± 0.00 | 0.73 ± 0 |")
    assert lines[3] == "| Ess-InfoGAIL | 0 | not run | not run | – | – | — |"


def test_the_periodic_rules_test_is_read_from_runs_with_and_without_a_selection():
    plain = {"results": {"test": {"normalized_return": [0.9, 0.5]}}}
    chosen = {"results": {"test": {"normalized_return": [0.8, 0.7]},
                          "selection": {"periodic_best_test": [0.3, 0.4]}}}
    np.testing.assert_allclose(report.normalized([plain, chosen], "periodic"), [[0.9, 0.5], [0.3, 0.4]])
    np.testing.assert_allclose(report.normalized([plain, chosen]), [[0.9, 0.5], [0.8, 0.7]])
    np.testing.assert_allclose(report.selected([plain, chosen]), [[0.8, 0.7]])
    assert report.selected([plain]) is None and report.normalized(None, "periodic") is None


def test_iqm_apart_only_where_the_intervals_do_not_overlap():
    high, low = np.full((3, 3), 0.9), np.full((3, 3), 0.3)
    high[0, 0], low[0, 0] = 1.0, 0.2  # some spread to resample
    assert report.iqm_apart(high, low, reps=50) and report.iqm_apart(low, high, reps=50)
    spread = np.array([[0.1, 0.5, 0.9], [0.3, 0.7, 1.0], [0.2, 0.6, 0.8]])
    assert not report.iqm_apart(spread, spread[::-1] + 0.05, reps=50)  # within the seeds' spread
    assert report.iqm_apart(high[:1], low, reps=50) is None  # one run has no interval


def test_moiq_level_is_the_lower_of_0_9_and_the_papers_cell_less_0_1():
    assert np.allclose(report.moiq_level("walker"), [0.89, 0.69, 0.75])  # paper 0.99, 0.79, 0.85
    prefs = [[0.9, 0.1], [0.5, 0.5], [0.1, 0.9]]
    assert report.below_level(np.array([[0.9, 0.7, 0.74], [0.88, 0.7, 0.76]]), "walker", prefs) == []
    assert report.below_level(np.array([[0.8, 0.9, 0.9]]), "walker", prefs) == ["[0.9, 0.1]"]


def labelled_run(seed, test, nmi=None, mean_action_nmi=None, chosen=None):
    results = {"test": {"normalized_return": test}}
    if chosen is not None:  # chosen by validation episodes; the periodic rule's test stays in "test"
        results = {"test": {"normalized_return": chosen}, "selection": {"periodic_best_test": test}}
    if nmi is not None:
        results["disentanglement"] = {"nmi": nmi, "ent": 0.1, "confusion": []}
        if mean_action_nmi is not None:
            results["disentanglement"]["mean action"] = {"nmi": mean_action_nmi, "ent": 0.1}
    return {"results": results, "provenance": {"seed": seed}}


def test_pa_table_compares_with_labelled_moiq_of_the_same_seeds_by_both_protocols():
    prefs = {"walker": [[0.9, 0.1], [0.5, 0.5], [0.1, 0.9]]}
    pa = {"walker": [labelled_run(1, [0.5, 0.5, 0.5], nmi=0.9, mean_action_nmi=0.5, chosen=[0.85, 0.8, 0.6])]}
    moiq = {"walker": [labelled_run(0, [0.0, 0.0, 0.0], chosen=[0.0, 0.0, 0.0]),  # another seed: not compared
                       labelled_run(1, [0.5, 0.5, 0.5], chosen=[0.9, 0.85, 0.9])]}
    table, verdict = report.pa_table(pa, moiq, prefs)
    assert "| Mo-Walker | 1 | 0.85, 0.80, 0.60 | 0.90, 0.85, 0.90 | 0.30 | 0.90 / 0.50 | 0.97 |" in table
    assert verdict["walker"] == ("NMI reaches the paper's less 0.1 by sampled; the return is more than 0.1 "
                                 "below MOIQ's on [0.1, 0.9]")
    old = {"walker": [labelled_run(1, [0.9, 0.8, 0.85], nmi=0.5)]}  # before both protocols were recorded
    table, verdict = report.pa_table(old, {}, prefs)
    assert "0.50 / not recorded" in table
    assert verdict["walker"] == ("NMI is below the paper's less 0.1 by every protocol recorded; fully labelled "
                                 "MOIQ of these seeds has not run")
    rows, _ = report.pa_table(pa, moiq, prefs, setting="averaged actor", header=False)
    assert rows.startswith("| Mo-Walker, averaged actor | 1 | 0.85, 0.80, 0.60 |") and "|---|" not in rows


def test_level_table_rows_per_rule_and_the_verdict_by_validation_where_recorded():
    prefs = {"walker": [[0.9, 0.1], [0.5, 0.5], [0.1, 0.9]], "hopper": [[0.8, 0.1, 0.1]] * 3}
    runs = {"walker": [labelled_run(0, [0.8, 0.8, 0.8]), labelled_run(1, [0.5, 0.5, 0.5], chosen=[0.9, 0.7, 0.8])],
            "hopper": [labelled_run(0, [0.7, 1.2, 0.9])]}  # level 0.74, 0.9, 0.87
    table, verdict = report.level_table(runs, prefs)
    assert "| Mo-Walker | periodic | 2 | 0.65, 0.65, 0.65 | 0.89, 0.69, 0.75 |" in table
    assert "| Mo-Walker | validation | 1 | 0.90, 0.70, 0.80 |" in table
    assert verdict["walker"] == "reaches the level on every preference (1 seed, validation rule)"
    assert verdict["hopper"] == "is below the level on [0.8, 0.1, 0.1] (1 seed, periodic rule)"
    rows, _ = report.level_table({"walker": runs["walker"]}, prefs, setting="averaged actor", header=False)
    assert rows.splitlines()[0].startswith("| Mo-Walker | periodic, averaged actor | 2 |")
    assert "| validation, averaged actor | 1 |" in rows and "|---|" not in rows


def test_pa_table_reads_one_rule_for_every_run_it_compares():
    prefs = {"walker": [[0.9, 0.1], [0.5, 0.5], [0.1, 0.9]]}
    pa = {"walker": [labelled_run(0, [0.5, 0.5, 0.5], nmi=0.9), labelled_run(1, [0.7, 0.7, 0.7], nmi=0.9,
                                                                             chosen=[0.9, 0.9, 0.9])]}
    table, _ = report.pa_table(pa, {}, prefs)
    assert "| Mo-Walker | 2 | 0.60, 0.60, 0.60 |" in table  # the periodic rule for both, not 0.70


def test_cross_scores_score_every_gait_by_every_preference_and_find_a_dominated_expert():
    prefs = [[0.8, 0.2], [0.2, 0.8]]
    R = np.array([[10.0, 6.0], [12.0, 4.0], [1.0, 5.0], [1.0, 5.0]])  # two episodes per expert
    M = report.cross_scores(R, [prefs[0]] * 2 + [prefs[1]] * 2, prefs)
    np.testing.assert_allclose(M, [[8.8 + 1.0, 2.2 + 4.0], [0.8 + 1.0, 0.2 + 4.0]])
    assert report.dominated(M) == [(1, 0, pytest.approx(6.2 / 4.2))]  # expert 0's gait beats expert 1 on ω_1
    assert report.dominated(np.diag([3.0, 2.0])) == []
    with pytest.raises(ValueError, match=r"No episode is labelled \[0.5, 0.5\]"):
        report.cross_scores(R, [prefs[0]] * 4, [[0.5, 0.5]])


def test_kept_against_last_says_when_the_ranking_kept_the_first_network():
    def run(best, scalar_returns):  # random scores 0, expert scores 10: normalized = return / 10
        history = [{"step": 1000 * (k + 1), "scalar_return": r} for k, r in enumerate(scalar_returns)]
        test = {"normalized_return": [v / 10 for v in scalar_returns[best]], "random_score": [0.0, 0.0],
                "expert_score": [10.0, 10.0]}
        return {"results": {"test": test, "history": history, "best": {"step": 1000 * (best + 1)}}}

    early = run(0, [[1.0, 9.0], [10.0, -20.0]])  # mean 0.5 first, then -0.5: the ranking keeps the first
    late = run(1, [[1.0, 1.0], [5.0, 5.0]])
    out = report.kept_against_last([early, late])
    assert out["steps"] == [1000, 2000] and out["first"] == [True, False]
    np.testing.assert_allclose(out["kept"], [0.3, 0.7])
    np.testing.assert_allclose(out["last"], [0.75, -0.75])


def gap_test(pref, scalar, length, expert=2000.0, random=0.0):
    return {"preferences": [pref], "scalar_return": [scalar], "length": [length], "expert_score": [expert],
            "random_score": [random], "normalized_return": [(scalar - random) / (expert - random)]}


def test_gap_split_parts_sum_to_the_shortfall_and_tell_falls_from_a_lower_rate():
    w = [0.1, 0.8, 0.1]
    falls, rate = report.gap_split(gap_test(w, 1000.0, 500.0), w)  # the expert's rate, half the steps
    assert (falls, rate) == pytest.approx((0.5, 0.0))
    falls, rate = report.gap_split(gap_test(w, 1500.0, 1000.0), w)  # every step, a lower rate
    assert (falls, rate) == pytest.approx((0.0, 0.25))
    test = gap_test(w, 600.0, 400.0, expert=2100.0, random=100.0)  # both, and a random score that is not 0
    falls, rate = report.gap_split(test, w)
    assert falls + rate == pytest.approx(1 - test["normalized_return"][0])
    assert (falls, rate) == pytest.approx(((1500 - 600) / 2000, (2100 - 1500) / 2000))
    with pytest.raises(ValueError):
        report.gap_split(test, [0.8, 0.1, 0.1])  # not one of its preferences


def test_gap_table_finds_the_cell_in_multi_and_single_preference_runs():
    w = [0.1, 0.8, 0.1]
    multi = gap_test([0.8, 0.1, 0.1], 2000.0, 1000.0)
    for k, v in gap_test(w, 1000.0, 500.0).items():  # the cell asked for is the second
        multi[k].append(v[0])
    single = gap_test(w, 1500.0, 1000.0)
    table, split = report.gap_table({"MOIQ": [{"results": {"test": multi}}], "IQ-Learn": [{"results": {"test": single}}],
                                     "GAIL": None}, w)
    assert split["MOIQ"] == pytest.approx([0.5, 0.0]) and split["IQ-Learn"] == pytest.approx([0.0, 0.25])
    assert "| MOIQ | 1 | 0.50 | 500 | 0.50 | 0.00 |" in table and "| GAIL | 0 | not run |" in table


def test_step_rates_take_the_healthy_reward_off_each_objective_per_step():
    w = [0.1, 0.8, 0.1]
    test = gap_test(w, 1000.0, 500.0)
    test["vector_return"] = [[600.0, 1200.0, 0.0]]  # 500 steps, +1 healthy on each objective
    np.testing.assert_allclose(report.step_rates(test, w), [0.2, 1.4, -1.0])
    np.testing.assert_allclose(report.step_rates(test, w, healthy=0.0), [1.2, 2.4, 0.0])
    with pytest.raises(ValueError):
        report.step_rates(test, [0.8, 0.1, 0.1])


def test_rate_table_averages_runs_and_lists_the_experts_first():
    w = [0.1, 0.8, 0.1]
    runs = []
    for rates in ([0.2, 1.0, -1.0], [0.4, 0.6, -0.8]):
        test = gap_test(w, 1.0, 1000.0)
        test["vector_return"] = [[1000.0 * (v + 1) for v in rates]]
        runs.append({"results": {"test": test}})
    table, rates = report.rate_table({"MOIQ": runs, "GAIL": None}, w, ["x", "height", "control"],
                                     experts={"expert": np.array([0.12, 1.39, -1.03])})
    np.testing.assert_allclose(rates["MOIQ"], [0.3, 0.8, -0.9])
    assert "GAIL" not in rates
    lines = table.splitlines()
    assert lines[0] == "| learner | seeds | x | height | control |" and lines[2] == "| expert | – | 0.12 | 1.39 | -1.03 |"
    assert lines[3] == "| MOIQ | 2 | 0.30 | 0.80 | -0.90 |" and lines[4] == "| GAIL | 0 | – | – | – |"


def test_reward_check_table_bolds_each_rows_best_expert_and_counts_agreement():
    check = {"preferences": [[0.9, 0.1], [0.1, 0.9]], "learned": [[5.0, 1.0], [0.0, 2.0]],
             "true": [[3.0, 4.0], [1.0, 2.0]], "learned_agrees": [True, True], "true_agrees": [False, True]}
    played = {**check, "policy_learned": [6.0, 1.0], "policy_true": [2.5, 0.5]}
    table, counts = report.reward_check_table({"MOIQ": check, "BC": None, "played": played}, ["fast", "slow"])
    lines = table.splitlines()
    assert lines[0] == ("| run | ω | learned: fast | learned: slow | true: fast | true: slow "
                        "| own expert first (learned / true) | own policy (learned / true) |")
    assert lines[2] == "| MOIQ | [0.9, 0.1] | **5** | 1 | 3 | **4** | yes / no | – |"
    assert lines[3] == "| MOIQ | [0.1, 0.9] | 0 | **2** | 1 | **2** | yes / yes | – |"
    assert lines[4].startswith("| BC | – | not run |") and lines[5].endswith("| yes / no | 6 / 2 |")
    assert counts == {"MOIQ": (2, 1), "played": (2, 1)}
    assert all(line.count("|") == lines[0].count("|") for line in lines)


def test_reward_verdict_reads_the_row_of_one_preference():
    check = {"preferences": [[0.9, 0.1], [0.5, 0.5], [0.1, 0.9]], "learned": [[5, 1, 0], [1, 4, 7], [0, 0, 3]],
             "learned_agrees": [True, False, True], "consensus": 3.0, "reward_norm": 0.5,
             "policy_learned": [4.0, 1.0, 3.5]}
    names = ["fast", "mid", "slow"]
    said = report.reward_verdict("MOIQ", check, row=1, experts=names)
    assert said == ("MOIQ: 2 of 3 preferences rank their own expert first; this one ranks the slow expert first "
                    "(fast 1, mid 4, slow 7), and its own policy scores 1; the preferences' rewards lie 3.0 times "
                    "their size apart")
    del check["policy_learned"]
    said = report.reward_verdict("MOIQ", check, row=0, experts=names)
    assert "this one does (fast 5, mid 1, slow 0);" in said and "own policy" not in said


def test_reward_checks_name_each_file_by_its_run(tmp_path):
    for algo, beta, seed in (("moiq", 0.0, 0), ("moiq_pa", 5.0, 2)):
        block = {"command": [], "config": {"step": 300_000, "run": {"algo": algo, "beta": beta, "seed": seed}}}
        write_results(tmp_path / f"results/hop/rewards_{algo}_seed{seed}.json", {"reward_check": {"beta": beta}}, block)
    checks = report.reward_checks("hop/rewards_*.json", tmp_path)
    assert checks == {"MOIQ β = 0, seed 0, 300 k": {"beta": 0.0}, "MOIQ-PA β = 5, seed 2, 300 k": {"beta": 5.0}}
    assert report.reward_checks("hop/none_*.json", tmp_path) == {}
