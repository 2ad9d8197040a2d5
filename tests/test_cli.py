"""The command line end to end on a tiny budget: files, provenance, resume (Chapter 4)."""

import json

import numpy as np
import pytest

from moirl_lite.cli import main
from moirl_lite.demos import Demonstrations
from moirl_lite.provenance import read_results

TINY = ["--steps", "300", "--warmup", "100", "--hidden", "16,16", "--batch-size", "32", "--eval-every", "150",
        "--no-progress"]


def test_expert_collect_train_evaluate(tmp_path):
    e = [tmp_path / f"e{i}.pt" for i in range(2)]
    for i, w in enumerate(["0.9,0.1", "0.1,0.9"]):
        assert main(["train-expert", "--preference", w, "--seed", str(i), *TINY, "--out", str(e[i]),
                     "--results", str(tmp_path / f"e{i}.json")]) == 0
    main(["collect", "--experts", str(e[0]), str(e[1]), "--episodes", "2", "--out", str(tmp_path / "d.npz"),
          "--results", str(tmp_path / "d.json")])
    demos = Demonstrations.load(tmp_path / "d.npz")
    assert demos.n_episodes == 4
    np.testing.assert_allclose(demos.preference, [[0.9, 0.1]] * 2 + [[0.1, 0.9]] * 2)

    config = tmp_path / "c.json"
    config.write_text(json.dumps({"preferences": [[0.9, 0.1], [0.1, 0.9]], "beta": 2.0}))
    args = ["train", "--algo", "moiq", "--config", str(config), "--demos", str(tmp_path / "d.npz"), *TINY,
            "--run-dir", str(tmp_path / "run"), "--actor-out", str(tmp_path / "best.pt"),
            "--results", str(tmp_path / "m.json")]
    main(args)
    first = read_results(tmp_path / "m.json")
    prov = first["provenance"]
    assert prov["config"]["beta"] == 2.0 and prov["config"]["steps"] == 300  # file, then flags
    assert prov["command"][:4] == ["python", "-m", "moirl_lite", "train"]
    assert set(prov) >= {"seed", "git", "wall_time_s", "machine", "versions", "written"}
    assert len(first["results"]["sweep"]["points"]) == 19
    assert (tmp_path / "run" / "checkpoint.pt").exists()
    main(args)  # the finished checkpoint is resumed: same numbers, no new training
    again = read_results(tmp_path / "m.json")
    assert again["results"]["history"] == first["results"]["history"]
    assert again["results"]["final"] == first["results"]["final"]

    main(["evaluate", "--actor", str(tmp_path / "best.pt"), "--demos", str(tmp_path / "d.npz"), "--episodes", "1",
          "--no-sweep", "--results", str(tmp_path / "ev.json")])
    ev = read_results(tmp_path / "ev.json")["results"]["scores"]
    assert ev["normalized_return"] == pytest.approx(first["results"]["best"]["normalized_return"])


def test_bad_demo_file_is_a_clear_error(tmp_path):
    (tmp_path / "junk.npz").write_bytes(b"not a zip file")
    with pytest.raises(ValueError, match="not a readable demonstration file"):
        main(["train", "--algo", "bc", "--demos", str(tmp_path / "junk.npz"), *TINY])


def test_collect_is_seeded(tmp_path):
    e = tmp_path / "e.pt"
    main(["train-expert", "--preference", "0.5,0.5", *TINY, "--out", str(e)])
    for k in (1, 2):
        main(["collect", "--experts", str(e), "--episodes", "3", "--seed", "7", "--out", str(tmp_path / f"d{k}.npz")])
    a, b = (Demonstrations.load(tmp_path / f"d{k}.npz") for k in (1, 2))
    np.testing.assert_array_equal(a.act, b.act)
