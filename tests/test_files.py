"""Round trips of the other file formats: results JSON with provenance, saved actors, checkpoints."""

import json
import pickle

import numpy as np
import pytest
import torch

from moirl_lite.nets import Actor, load_actor, save_actor
from moirl_lite.provenance import provenance, read_results, write_results
from moirl_lite.train import load_checkpoint


def test_results_round_trip_with_provenance(tmp_path):
    results = {"scores": np.array([0.5, 1.0]), "n": np.int64(3), "nested": {"x": (1, 2)}}
    block = provenance({"seed": 4}, 4, 1.234, ["python", "-m", "moirl_lite", "train"])
    path = write_results(tmp_path / "r" / "x.json", results, block)
    back = read_results(path)
    assert back["results"] == {"scores": [0.5, 1.0], "n": 3, "nested": {"x": [1, 2]}}
    assert back["provenance"]["wall_time_s"] == 1.23 and back["provenance"]["seed"] == 4
    assert len(back["provenance"]["git"]["commit"]) in (40, 7)  # a commit, or "unknown"
    assert back["provenance"]["versions"]["torch"].split("+")[0] == torch.__version__.split("+")[0]
    numerics = back["provenance"]["numerics"]  # how this run rounded: the mode, MKL's branch, the CPU
    assert {"mode", "mkl_cbwr", "mkl_branch", "torch_cpu_capability", "cpu_model", "probe"} <= set(numerics)
    assert back["provenance"]["machine"]["cpu_model"] == numerics["cpu_model"]
    (tmp_path / "bad.json").write_text(json.dumps({"results": 1}))
    with pytest.raises(ValueError, match="needs 'results' and 'provenance'"):
        read_results(tmp_path / "bad.json")
    (tmp_path / "cut.json").write_text('{"results": ')
    with pytest.raises(ValueError, match="not a readable results file"):
        read_results(tmp_path / "cut.json")


def test_actor_round_trip(tmp_path):
    torch.manual_seed(0)
    actor = Actor(2, 2, 2, (8, 8), [0, 0], [11, 11])
    meta = {"obs_dim": 2, "act_dim": 2, "pref_dim": 2, "hidden": [8, 8], "obs_low": [0, 0], "obs_high": [11, 11]}
    save_actor(actor, tmp_path / "a.pt", meta)
    back, meta_back = load_actor(tmp_path / "a.pt")
    obs, w = torch.rand(5, 2) * 11, torch.tensor([[0.3, 0.7]] * 5)
    assert torch.equal(actor.mode(obs, w), back.mode(obs, w)) and meta_back == meta


class Evil:
    def __reduce__(self):
        return (print, ("this would run arbitrary code",))


def test_pickled_code_in_weights_is_refused(tmp_path):
    torch.save({"actor": Evil(), "meta": "{}"}, tmp_path / "evil.pt")
    with pytest.raises(ValueError, match="not a saved actor .UnpicklingError"):
        load_actor(tmp_path / "evil.pt")
    with pytest.raises(pickle.UnpicklingError):
        load_checkpoint(tmp_path / "evil.pt")
