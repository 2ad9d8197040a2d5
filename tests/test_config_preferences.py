import numpy as np
import pytest

from moirl_lite import (
    budget,
    fast_mode,
    projection_sweep,
    simplex_grid,
    sweep_for,
    transfer_sweep,
    validate_preference,
    validate_preferences,
)


@pytest.mark.parametrize(
    "env, expected",
    [
        ({}, False),
        ({"CI": "true"}, True),
        ({"MOIRL_FAST": "1"}, True),
        ({"MOIRL_FAST": "0", "CI": "true"}, False),
        ({"MOIRL_FAST": "off"}, False),
    ],
)
def test_fast_mode_reads_moirl_fast_then_ci(monkeypatch, env, expected):
    monkeypatch.delenv("CI", raising=False)
    monkeypatch.delenv("MOIRL_FAST", raising=False)
    for key, value in env.items():
        monkeypatch.setenv(key, value)
    assert fast_mode() is expected
    assert budget(full="full", fast="fast") == ("fast" if expected else "full")


def test_fast_mode_rejects_nonsense(monkeypatch):
    monkeypatch.setenv("MOIRL_FAST", "maybe")
    with pytest.raises(ValueError, match="MOIRL_FAST"):
        fast_mode()


@pytest.mark.parametrize("flags, cbwr, aten", [
    ({"avx2", "fma"}, "AVX2", None),  # an AMD EPYC or an Intel desktop
    ({"avx2", "avx512f"}, "AVX2", "avx2"),  # an Intel Xeon: torch's AVX-512 kernels are pinned down too
    ({"sse2"}, "COMPATIBLE", None),  # no AVX2: MKL's SSE2 branch
])
def test_portable_numerics_pins_mkl_and_torch_by_cpu(monkeypatch, flags, cbwr, aten):
    from moirl_lite import config

    for var in ("MKL_CBWR", "ATEN_CPU_CAPABILITY", "MOIRL_NUMERICS"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setattr(config, "_cpu_flags", lambda: flags)
    assert config.apply_numerics_mode() == "portable"
    import os

    assert os.environ["MKL_CBWR"] == cbwr and os.environ.get("ATEN_CPU_CAPABILITY") == aten


def test_numerics_mode_never_overrides_the_user_and_rejects_nonsense(monkeypatch):
    import os

    from moirl_lite import config

    monkeypatch.setattr(config, "_cpu_flags", lambda: {"avx2", "avx512f"})
    monkeypatch.setenv("MKL_CBWR", "COMPATIBLE")
    monkeypatch.delenv("ATEN_CPU_CAPABILITY", raising=False)
    config.apply_numerics_mode()
    assert os.environ["MKL_CBWR"] == "COMPATIBLE"
    monkeypatch.delenv("MKL_CBWR")
    monkeypatch.delenv("ATEN_CPU_CAPABILITY")
    monkeypatch.setenv("MOIRL_NUMERICS", "native")
    assert config.apply_numerics_mode() == "native"
    assert "MKL_CBWR" not in os.environ and "ATEN_CPU_CAPABILITY" not in os.environ
    monkeypatch.setenv("MOIRL_NUMERICS", "fastest")
    with pytest.raises(ValueError, match="MOIRL_NUMERICS='fastest'"):
        config.apply_numerics_mode()


def test_the_test_process_runs_the_mode_it_reports():
    """What provenance records is what MKL runs: the library set the branch before torch's first product."""
    import os

    from moirl_lite.provenance import mkl_branch, numerics

    block = numerics()
    assert block["mkl_cbwr"] == os.environ.get("MKL_CBWR") and block["mkl_branch"] == mkl_branch()
    if block["mode"] == "portable":
        assert block["mkl_cbwr"] and block["mkl_branch"] not in (None, "OFF")
    assert len(block["probe"]) == 16 and block["cpu_model"]


@pytest.mark.parametrize(
    "omega, dim, message",
    [
        ([0.5, 0.6], 2, "sums to"),
        ([1.2, -0.2], 2, "negative"),
        ([0.5, 0.5], 3, "3 objectives"),
        ([[0.5, 0.5]], None, "1-D"),
        ([np.nan, 1.0], 2, "non-finite"),
    ],
)
def test_preferences_off_the_simplex_raise(omega, dim, message):
    with pytest.raises(ValueError, match=message):
        validate_preference(omega, dim)


def test_valid_preferences_pass_through():
    np.testing.assert_array_equal(validate_preference([0.25, 0.75], 2), [0.25, 0.75])
    with pytest.raises(ValueError):
        validate_preferences([[0.5, 0.5], [0.9, 0.2]])


def test_simplex_grid_counts_and_sums():
    g2 = simplex_grid(2, 20)
    assert g2.shape == (21, 2)
    g3 = simplex_grid(3, 10)
    assert g3.shape == (66, 3)  # C(12, 2)
    np.testing.assert_allclose(g3.sum(axis=1), 1.0)
    assert len({tuple(p) for p in g3}) == 66


def test_transfer_sweep_is_the_papers():
    W = transfer_sweep()
    assert W.shape == (19, 2)
    np.testing.assert_allclose(W[0], [0.95, 0.05])
    np.testing.assert_allclose(W[-1], [0.05, 0.95])
    np.testing.assert_allclose(W.sum(axis=1), 1.0)
    assert transfer_sweep(interior_only=False).shape == (21, 2)


def test_projection_sweep_is_figure_10s():
    W = projection_sweep()
    assert W.shape == (21, 3)
    np.testing.assert_allclose(W.sum(axis=1), 1.0)
    np.testing.assert_allclose(W[0], [0.7, 0.2, 0.1])  # i = 1 of the first edge
    np.testing.assert_allclose(W[6], [0.1, 0.8, 0.1])  # i = 7: all weight moved to objective 1
    np.testing.assert_allclose(W[13], [0.1, 0.1, 0.8])
    np.testing.assert_allclose(W[20], [0.1, 0.1, 0.8])
    assert np.all(np.isclose(W, 0.1).sum(axis=1) >= 1)  # one objective always stays at 0.1
    assert sweep_for(2).shape == (19, 2) and sweep_for(3).shape == (21, 3)
    with pytest.raises(ValueError):
        sweep_for(5)


def test_sweep_edges_split_figure_10s_sweep_into_its_three_panels():
    from moirl_lite.preferences import sweep_edges

    edges = sweep_edges(projection_sweep())
    assert [dims for _, dims in edges] == [(0, 1), (1, 2), (0, 2)]
    assert [rows.tolist() for rows, _ in edges] == [list(range(7)), list(range(7, 14)), list(range(14, 21))]
    (rows, dims), = sweep_edges(transfer_sweep())  # two objectives: one edge, all 19 rows
    assert dims == (0, 1) and len(rows) == 19
    with pytest.raises(ValueError, match="exactly two objectives"):
        sweep_edges([[0.6, 0.2, 0.2], [0.4, 0.3, 0.3]])  # weight moves from one objective to two
    with pytest.raises(ValueError, match="one preference"):
        sweep_edges(np.vstack([projection_sweep(), [[0.5, 0.4, 0.1]]]))


def test_plot_projections_draws_each_edges_two_moving_objectives():
    import matplotlib

    matplotlib.use("Agg")
    from moirl_lite.plotting import plot_projections

    W = projection_sweep()
    points = np.random.default_rng(0).normal(size=(21, 3))
    axes = plot_projections(points, W, objective_names=["x", "h", "c"])
    for ax, rows, (i, j) in zip(axes, (range(7), range(7, 14), range(14, 21)), ((0, 1), (1, 2), (0, 2))):
        x, y = ax.lines[0].get_data()
        np.testing.assert_allclose(x, points[list(rows), i])
        np.testing.assert_allclose(y, points[list(rows), j])
    assert axes[1].get_xlabel() == "h return" and axes[1].get_ylabel() == "c return"
    with pytest.raises(ValueError, match="return vectors"):
        plot_projections(points[:20], W)


@pytest.mark.parametrize("bad, key", [
    ({"absorbing": "false"}, "absorbing"), ({"steps": 1.5}, "steps"), ({"alpha": -0.1}, "alpha"),
    ({"gamma": 1.5}, "gamma"), ({"hidden": [64, 0]}, "hidden"), ({"buffer_size": 10}, "buffer_size"),
    ({"warmup": 30_000}, "warmup"), ({"iq_loss": "chi"}, "iq_loss"), ({"env_id": 3}, "env_id"),
    ({"window": 0}, "window"), ({"eval_episodes": 0}, "eval_episodes"), ({"lr": float("nan")}, "lr"),
    ({"critic": "scalar"}, "critic"), ({"algo": "sac", "critic": "both"}, "critic"),
])
def test_train_config_names_the_setting_it_refuses(bad, key):
    from moirl_lite.train_config import TrainConfig

    with pytest.raises(ValueError, match=f"^{key}"):
        TrainConfig(**bad)


def test_train_config_refuses_unknown_keys_and_keeps_numpy_numbers():
    from moirl_lite.train_config import config_from_dict

    with pytest.raises(ValueError, match="unknown setting 'betta'"):
        config_from_dict({"betta": 5})
    config = config_from_dict({"steps": np.int64(5000), "beta": np.float32(2), "hidden": [np.int64(8)]})
    assert type(config.steps) is int and type(config.beta) is float and config.hidden == (8,)


def test_tune_allocator_serves_an_activation_sized_block_from_the_heap():
    """After config.tune_allocator, a 1 MiB block (a 256×256 activation of a 1 000-row batch) comes from the
    heap, which keeps it for reuse; by default glibc maps it fresh with mmap, and each first touch of it
    page-faults (the SAC update's case, Chapter 0). Counted by glibc's own ``mallinfo2``, in fresh processes.

    (Counting the page faults of a training loop instead is not a stable test: glibc raises its mmap
    threshold by itself once such a block is freed, at a moment that varies from run to run.)"""
    import ctypes
    import platform
    import subprocess
    import sys

    if platform.libc_ver()[0] != "glibc" or not hasattr(ctypes.CDLL(None), "mallinfo2"):
        pytest.skip("tune_allocator only sets glibc's malloc (mallinfo2: glibc 2.33 or later)")
    probe = ("import ctypes, sys\n"
             "from moirl_lite.config import tune_allocator\n"
             "class Info(ctypes.Structure):\n"
             "    _fields_ = [(n, ctypes.c_size_t) for n in ('arena', 'ordblks', 'smblks', 'hblks', 'hblkhd',\n"
             "                'usmblks', 'fsmblks', 'uordblks', 'fordblks', 'keepcost')]\n"
             "libc = ctypes.CDLL(None)\n"
             "libc.mallinfo2.restype, libc.malloc.restype = Info, ctypes.c_void_p\n"
             "ok = tune_allocator() if sys.argv[1] == 'tuned' else None\n"
             "before = libc.mallinfo2().hblks\n"
             "block = libc.malloc(1 << 20)\n"
             "print(ok, libc.mallinfo2().hblks - before)\n"
             "libc.free(ctypes.c_void_p(block))\n")
    mapped = {}
    for mode in ("default", "tuned"):
        out = subprocess.run([sys.executable, "-c", probe, mode], capture_output=True, text=True, check=True)
        ok, count = out.stdout.split()
        mapped[mode] = int(count)
    assert ok == "True" and mapped == {"default": 1, "tuned": 0}, mapped
