"""Multi-seed training (agents.multiseed): each member is its single run, bit for bit with seed_parallel "loop"
and to a tolerance with "vmap"; the member layout; resume after SIGKILL at any moment, between two members'
checkpoint writes included; one clear error per bad input."""

import json

import numpy as np
import pytest

from agents import checkpoint, load_policy, train
from agents import evaluate as evaluate_cli
from agents.cli import parse_seeds
from agents.config import make_config
from agents.envs import make_env
from agents.multiseed import (
    MEMBER_BYTES,
    MultiSeedTrainer,
    check_memory,
    member_configs,
    member_dir,
    memory_estimate,
)
from agents.policy import evaluate
from agents.trainer import Trainer, seeds
from tests.helpers.multiseed import MEMBERS
from tests.helpers.multiseed import assert_same_members as _assert_same_members
from tests.helpers.multiseed import multiseed_cli as _cli
from tests.helpers.multiseed import summary as _summary
from tests.helpers.train_cli import TINY
from tests.helpers.train_cli import final_arrays as _agent
from tests.helpers.train_cli import rows as _rows

SMALL = dict(steps=1000, heatup_steps=200, actor_hidden=(32, 32), critic_hidden=(32, 32), batch_size=16,
             update_every=10, eval_every_episodes=2, eval_episodes=1, final_eval_episodes=2,
             checkpoint_every_steps=300)


def _assert_same_run(single, member):
    assert _rows(single) == _rows(member)
    assert _summary(single) == _summary(member)
    a, b = _agent(single), _agent(member)
    assert a.keys() == b.keys()
    for key in a:
        assert np.array_equal(a[key], b[key]), key
    best_a, best_b = checkpoint.read(single, "best")[0]["actor"], checkpoint.read(member, "best")[0]["actor"]
    for key in best_a:
        assert np.array_equal(best_a[key], best_b[key]), key


@pytest.fixture(scope="module")
def multi_run(tmp_path_factory):
    """A finished 4-member run (flex_reacher/stay, levels 0 and 8, seeds 0 and 1), seed_parallel "loop"."""
    root = tmp_path_factory.mktemp("multi")
    configs = member_configs(make_config("paper", domain="flex_reacher", task="stay", **SMALL), [0, 1], [0, 8])
    MultiSeedTrainer(configs, root / "run", seed_parallel="loop", progress=False).train()
    return root / "run", configs


def test_each_member_is_its_single_run_bit_for_bit(multi_run, tmp_path):
    run, configs = multi_run
    for cfg in configs[::3]:  # levels 0 and 8, seeds 0 and 1
        Trainer(cfg, tmp_path / f"single-{cfg.flex}-{cfg.seed}", progress=False).train()
        _assert_same_run(tmp_path / f"single-{cfg.flex}-{cfg.seed}", member_dir(run, cfg, several_levels=True))


def test_members_are_ordinary_run_directories(multi_run):
    run, configs = multi_run
    assert json.loads((run / "multiseed.json").read_text())["seeds"] == [0, 1]
    for cfg in configs:
        directory = run / f"flex{cfg.flex}" / f"seed_{cfg.seed}"
        assert json.loads((directory / "config.json").read_text())["seed"] == cfg.seed
        summary = json.loads((directory / "summary.json").read_text())
        assert summary["steps"] == 1000 and summary["updates"] == 800 and summary["seed"] == cfg.seed
        policy = load_policy(directory, "best")  # what flexsuite-eval reads: it scores the summary's return
        final = evaluate(make_env(cfg, seeds(cfg.seed)["final_env"]), policy, cfg.final_eval_episodes)
        assert final["return"] == summary["final_eval_return"]
    rows = {cfg.seed: _rows(run / "flex0" / f"seed_{cfg.seed}") for cfg in configs[:2]}
    assert rows[0] != rows[1]  # the seeds are independent runs


def test_members_with_early_episode_ends_match_their_single_runs(tmp_path):
    """`reach` ends where the tip reaches the goal (often early here), so members reset at different steps."""
    cfg = make_config("modern", domain="flex_reacher", task="reach", **{**SMALL, "steps": 800})
    configs = member_configs(cfg, [3], [0, 8])
    MultiSeedTrainer(configs, tmp_path / "run", seed_parallel="loop", progress=False).train()
    lengths = []
    for member_cfg in configs:
        single = tmp_path / f"single-{member_cfg.flex}"
        Trainer(member_cfg, single, progress=False).train()
        _assert_same_run(single, member_dir(tmp_path / "run", member_cfg, several_levels=True))
        lengths += [r["length"] for r in _rows(single) if r["kind"] == "train"]
    assert min(lengths) < 200, "no episode ended early: the test would not exercise a member resetting alone"


def test_members_drawing_their_levels_with_overlapped_updates_match_their_single_runs(tmp_path):
    """--flex-range and --overlap-updates hold for several seeds as for one: each member is its single run (the
    checkpoints at episode ends, where both wait for the updates in flight)."""
    cfg = make_config("modern", domain="flex_reacher", task="stay",
                      **{**SMALL, "steps": 600, "flex": None, "flex_range": (1, 8), "overlap_updates": True,
                         "checkpoint_every_steps": 400})
    configs = member_configs(cfg, [0, 1], [None])
    MultiSeedTrainer(configs, tmp_path / "run", seed_parallel="loop", progress=False).train()
    for member_cfg in configs:
        single = tmp_path / f"single-{member_cfg.seed}"
        Trainer(member_cfg, single, progress=False).train()
        _assert_same_run(single, member_dir(tmp_path / "run", member_cfg, several_levels=False))
    assert _rows(tmp_path / "run" / "seed_0") != _rows(tmp_path / "run" / "seed_1")


def test_vmap_members_agree_with_single_runs_to_a_tolerance(tmp_path):
    """XLA's batched matrix products round differently in the last bit: after 20 chunks of 10 updates the
    parameters agree to 1e-4 (relative to their size), the metrics rows' returns to 1e-5."""
    cfg = make_config("modern", domain="flex_reacher", task="stay", **{**SMALL, "steps": 400})
    configs = member_configs(cfg, [0, 1], [4])
    MultiSeedTrainer(configs, tmp_path / "run", seed_parallel="vmap", progress=False).train()
    for member_cfg in configs:
        single = tmp_path / f"single-{member_cfg.seed}"
        Trainer(member_cfg, single, progress=False).train()
        member = member_dir(tmp_path / "run", member_cfg, several_levels=False)
        a, b = _agent(single), _agent(member)
        for key in a:
            if a[key].dtype.kind == "f":
                scale = max(float(np.abs(a[key]).max()), 1e-3)
                assert np.abs(a[key] - b[key]).max() <= 1e-4 * scale, key
        returns = [(x["return"], y["return"]) for x, y in zip(_rows(single), _rows(member), strict=True)]
        assert np.allclose(*zip(*returns, strict=True), rtol=1e-5, atol=1e-5)


# `cli_reference` (tests/conftest.py): the CLI's multi-seed run of MEMBERS, never killed.


# 4 members, a checkpoint every 300 steps: latest/ writes 1-4 at step 300, 5-8 at step 600.
@pytest.mark.parametrize("when", ["step:450", "checkpoint:latest:6", "checkpoint:latest:7", "final"])
def test_sigkill_then_resume_ends_as_the_run_never_killed(cli_reference, tmp_path, when):
    run = tmp_path / "run"
    killed = _cli(run, kill=when)
    assert killed.returncode == -9, killed.stderr
    steps = {int(checkpoint.read_meta(d, "latest")["step"]) for d in run.glob("flex*/seed_*")
             if (d / "latest").exists()}
    if when.startswith("checkpoint:latest:") and int(when.rsplit(":", 1)[1]) > 5:
        assert steps == {300, 600}, steps  # killed between two members' writes: they disagree
    resumed = _cli(run, "--resume")
    assert resumed.returncode == 0, resumed.stderr
    _assert_same_members(cli_reference, run)


@pytest.mark.parametrize("args, message", [
    (["--seeds", "0,0"], "seed 0 twice"),
    (["--seeds", "3-1"], "is empty"),
    (["--seeds", "a"], "cannot read 'a'"),
    (["--seeds", "0-1", "--flex", "0,0"], "level 0 is given twice"),
    (["--seeds", "0-1", "--flex", "9"], "unknown flex level 9"),
    (["--seeds", "0-1", "--suite", "dm_control", "--domain", "cartpole", "--task", "balance"],
     "train dm_control tasks one --seed at a time"),
    (["--seed-parallel", "loop"], "--seed-parallel applies to several seeds"),
    (["--seeds", "0-1", "--seed-parallel", "jit"], "invalid choice: 'jit'"),
    (["--seeds", "0-1", "--threads", "-1"], "expected an integer >= 0"),
    (["--seeds", "0-4294967295"], "names 4294967296 seeds or more; a multi-seed run trains at most 1024 members"),
    (["--seeds", "0-5000"], "at most 1024 members"),
    (["--seeds", "0-199", "--flex", "0-8"], "9 levels x 200 seeds make 1800 members; a multi-seed run trains at "
                                           "most 1024"),
    (["--seeds", "0-3", "--steps", "1000000000", "--replay-size", "1000000000"],
     "GiB are available: train fewer members per run or lower --replay-size"),
])
def test_bad_input_is_one_clear_error_and_writes_nothing(tmp_path, capsys, args, message):
    base = ["--domain", "flex_reacher", "--task", "stay", "--steps", "300", "--run-dir", str(tmp_path / "run")]
    assert train.main([*base, *args]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err
    assert not (tmp_path / "run").exists()


def test_seeds_are_parsed_in_linear_time():
    """200,000 seeds: the membership check was quadratic (40,000 took 14 s, these would take about 6 minutes)."""
    seeds = parse_seeds("0-199999", limit=200_000)
    assert seeds == tuple(range(200_000))
    assert parse_seeds("7, 0-2 5") == (7, 0, 1, 2, 5)
    with pytest.raises(ValueError, match="seed 1 twice"):
        parse_seeds("0-2,1")


def test_the_memory_estimate_counts_the_full_replays(tmp_path):
    cfg = make_config("paper", domain="flex_reacher", task="stay", steps=2_000_000)  # replay 1e6 transitions
    need = memory_estimate(cfg, 10, obs_dim=6, act_dim=2)
    assert need == 10 * (MEMBER_BYTES + 1_000_000 * (6 + 6 + 2 + 2) * 4)
    check_memory(cfg, 10, 6, 2, available=need)
    with pytest.raises(ValueError, match=r"10 members need about 0\.6 GiB .* but 0\.5 GiB are available"):
        check_memory(cfg, 10, 6, 2, available=2**29)


def test_eval_on_a_multi_seed_run_names_its_members(cli_reference, capsys):
    assert evaluate_cli.main([str(cli_reference), "--episodes", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "is a multi-seed run (multiseed.json) of 4 members" in err, err
    assert f"{cli_reference / 'flex0' / 'seed_0'}" in err and "give one member's directory" in err
    assert evaluate_cli.main([str(cli_reference / "flex8" / "seed_1"), "--episodes", "1"]) == 0


def test_resume_refuses_new_members_and_a_fresh_start_refuses_the_run(cli_reference, capsys):
    assert train.main(["--run-dir", str(cli_reference), "--resume", "--seeds", "0-3"]) == 2
    assert "resume it with those" in capsys.readouterr().err
    assert train.main([*TINY, *MEMBERS, "--run-dir", str(cli_reference)]) == 2
    assert "already holds a multi-seed run" in capsys.readouterr().err


def test_members_must_share_every_setting_but_level_and_seed(tmp_path):
    a = make_config("paper", domain="flex_reacher", task="stay", **SMALL)
    b = make_config("paper", domain="flex_reacher", task="stay", **{**SMALL, "actor_lr": 3e-4}, seed=1)
    with pytest.raises(ValueError, match="they differ in actor_lr"):
        MultiSeedTrainer([a, b], tmp_path / "run")
    assert not (tmp_path / "run").exists()


def test_a_diverging_member_stops_the_run_naming_it(tmp_path, capsys):
    run = tmp_path / "run"
    assert train.main([*TINY, *MEMBERS, "--run-dir", str(run), "--actor-lr", "1e8", "--critic-lr", "1e8"]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert f"{run / 'flex0' / 'seed_0'}: learning diverged: the critic loss is inf" in err, err
    assert err.startswith("flexsuite-train: error:")
    assert all(not (d / "summary.json").exists() for d in run.glob("flex*/seed_*"))
