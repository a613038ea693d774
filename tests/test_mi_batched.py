"""The random-policy collector (analysis.rollouts.collect_random_policy, one BatchedEnv) against one dm_env
environment's episodes, the ``.npz``
rollouts files (analysis.rollouts_io) and ``flexsuite-mi --collect-only`` / ``--rollouts``."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("flexsuite.suite", reason="flexsuite.suite is needed to collect rollouts")

from analysis import rollouts
from analysis.rollouts import collect_random_policy

COLLECTOR_META = ("n_envs",)  # the only meta that says how, not what, was collected


def one_environment(domain, task, flex, sensors, episodes, seed) -> rollouts.Rollouts:
    """The reference: ``episodes`` episodes of one ``suite.load(..., random=seed)`` environment run back to back by
    `flexsuite.rollout.run_episode` under ``random_policy(spec, default_rng(seed))``, every step recorded from the
    timestep and the composer task (its diagnostics in metres and its end-effector)."""
    from flexsuite import suite
    from flexsuite.rollout import random_policy, run_episode
    from flexsuite.sensors import constant_channels

    env = suite.load(domain, task, task_kwargs=dict(flex=flex, sensors=sensors, random=seed))
    keys = rollouts.position_keys(env)
    obs, pos, reward, episode, step = {k: [] for k in env.observation_spec()}, {}, [], [], []
    policy = random_policy(env.action_spec(), np.random.default_rng(seed))
    ee_name = None

    def record(timestep, action) -> None:
        nonlocal ee_name
        if action is None:
            step.append(None)  # marks the reset
            return
        for k, v in timestep.observation.items():
            obs[k].append(np.asarray(v, dtype=np.float64).reshape(-1))
        diagnostics = env.task.diagnostics(env.physics)
        row = {k: np.asarray(diagnostics[k], dtype=np.float64).reshape(-1) for k in keys}
        ee_name, ee = rollouts.end_effector(env)
        row.setdefault(ee_name, ee)
        for k, v in row.items():
            pos.setdefault(k, []).append(v)
        reward.append(float(timestep.reward))
        episode.append(len(episode) and episode[-1] + (step[-1] is None))
        step.append(0 if step[-1] is None else step[-1] + 1)

    for _ in range(episodes):
        run_episode(env, policy, record)
    steps = [t for t in step if t is not None]
    labels = np.cumsum([t == 0 for t in steps]) - 1
    meta = dict(domain=domain, task=task, flex=flex, sensors=sensors, seed=seed, episodes=episodes,
                end_effector=ee_name, n_envs=1)
    return rollouts.Rollouts({k: np.stack(v) for k, v in obs.items()}, {k: np.stack(v) for k, v in pos.items()},
                             np.asarray(reward), labels.astype(np.int64), np.asarray(steps, dtype=np.int64), meta,
                             constant_channels(env))


def assert_same_rollouts(a: rollouts.Rollouts, b: rollouts.Rollouts, meta: bool = True) -> None:
    """Equal keys in order, arrays equal bit for bit with equal dtypes, equal constant channels (and meta but
    for how it was collected)."""
    assert list(a.observations) == list(b.observations) and list(a.positions) == list(b.positions)
    pairs = [(f"observation {k}", a.observations[k], b.observations[k]) for k in a.observations]
    pairs += [(f"position {k}", a.positions[k], b.positions[k]) for k in a.positions]
    pairs += [(name, getattr(a, name), getattr(b, name)) for name in ("reward", "episode", "step")]
    for name, x, y in pairs:
        assert x.dtype == y.dtype and x.shape == y.shape, name
        np.testing.assert_array_equal(x, y, err_msg=name)
    assert a.constant == b.constant
    if meta:
        assert {k: v for k, v in a.meta.items() if k not in COLLECTOR_META} == {
            k: v for k, v in b.meta.items() if k not in COLLECTOR_META}


def simulation_part(data: rollouts.Rollouts, first: int, count: int) -> rollouts.Rollouts:
    """Episodes first..first+count-1 of ``data``, relabelled from 0."""
    part = data.select_episodes(np.arange(first, first + count))
    part.episode = part.episode - first
    return part


@pytest.mark.parametrize(("domain", "task"), [("flex_reacher", "stay"), ("flex_thrower", "throw"),
                                              ("flex_ant", "walk")])
def test_one_simulation_is_one_environments_episodes_bit_for_bit(domain, task):
    single = one_environment(domain, task, 3, "both", episodes=2, seed=5)
    collected = collect_random_policy(domain, task, 3, "both", episodes=2, seed=5)  # n_envs=1 by default
    assert_same_rollouts(single, collected)
    assert collected.meta == single.meta and collected.meta["end_effector"] in collected.positions


def test_each_simulation_is_its_own_environments_collection_with_early_ends():
    # level-0 `reach` ends at the goal: with seed 0 the first simulation's episodes are 123, 200 and 43 steps
    batched = collect_random_policy("flex_reacher", "reach", 0, "both", episodes=7, seed=0, n_envs=3)
    lengths = np.bincount(batched.episode)
    assert (lengths < 200).any(), "no early end: the variable-length path went untested"
    first = 0
    for i, count in enumerate([3, 2, 2]):  # 7 episodes dealt to 3 simulations, simulation-major labels
        single = collect_random_policy("flex_reacher", "reach", 0, "both", episodes=count, seed=i)
        assert_same_rollouts(single, simulation_part(batched, first, count), meta=False)
        first += count
    assert first == batched.meta["episodes"] == 7 and batched.meta["n_envs"] == 3
    assert np.all(np.diff(batched.episode) >= 0)  # rows sorted by episode, then step
    np.testing.assert_array_equal(batched.step, np.concatenate([np.arange(n) for n in lengths]))


def test_max_samples_finishes_the_episodes_under_way():
    collected = collect_random_policy("flex_reacher", "reach", 0, "angles", max_samples=250, seed=1)
    episodes = collected.meta["episodes"]  # the first episodes whose samples reach 250, the last one whole
    assert_same_rollouts(one_environment("flex_reacher", "reach", 0, "angles", episodes, seed=1), collected)
    assert len(collected) >= 250 > len(collected.select_episodes(np.arange(episodes - 1)))
    batched = collect_random_policy("flex_reacher", "reach", 0, "angles", max_samples=500, seed=1, n_envs=2)
    assert 500 <= len(batched) < 500 + 2 * 200
    # each simulation ran whole episodes, the first ones of its own stream: find where simulation 0's end
    own = [collect_random_policy("flex_reacher", "reach", 0, "angles", episodes=6, seed=1 + i)
           for i in range(2)]
    lengths = [np.bincount(r.episode).tolist() for r in (batched, *own)]
    splits = [k for k in range(1, len(lengths[0]))
              if lengths[0][:k] == lengths[1][:k] and lengths[0][k:] == lengths[2][:len(lengths[0]) - k]]
    assert splits, lengths
    k = splits[0]
    assert_same_rollouts(simulation_part(own[0], 0, k), simulation_part(batched, 0, k), meta=False)
    rest = len(lengths[0]) - k
    assert_same_rollouts(simulation_part(own[1], 0, rest), simulation_part(batched, k, rest), meta=False)


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="episodes or max_samples"):
        collect_random_policy("flex_reacher", "stay", 0, "angles")
    with pytest.raises(ValueError, match="n_envs 3 is more than the 2 episodes"):
        collect_random_policy("flex_reacher", "stay", 0, "angles", episodes=2, n_envs=3)
    with pytest.raises(ValueError, match="n_envs must be an integer >= 1"):
        collect_random_policy("flex_reacher", "stay", 0, "angles", episodes=2, n_envs=0)
    with pytest.raises(ValueError, match="out of range"):
        collect_random_policy("flex_reacher", "stay", 0, "angles", episodes=2, seed=2**32 - 1, n_envs=2)


def test_npz_round_trip_keeps_arrays_dtypes_and_meta(tmp_path):
    from analysis.rollouts_io import load_rollouts, save_rollouts

    data = collect_random_policy("flex_ant", "walk", 2, "both", episodes=2, seed=4, n_envs=2)
    path = save_rollouts(data, tmp_path / "ant")
    assert path == str(tmp_path / "ant.npz")
    back = load_rollouts(path)
    assert_same_rollouts(data, back)
    assert back.meta == data.meta and back.constant == data.constant
    with pytest.raises(ValueError, match="exists"):  # never overwritten silently
        save_rollouts(data, path)
    save_rollouts(simulation_part(data, 0, 1), path, overwrite=True)
    assert len(load_rollouts(path)) == np.count_nonzero(data.episode == 0)


def test_loading_refuses_what_is_not_a_rollouts_file(tmp_path):
    from analysis.rollouts_io import load_rollouts

    with pytest.raises(ValueError, match="does not exist"):
        load_rollouts(tmp_path / "missing.npz")
    (tmp_path / "text.npz").write_text("not a zip")
    with pytest.raises(ValueError, match="is not a rollouts file"):
        load_rollouts(tmp_path / "text.npz")
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(ValueError, match="is not a rollouts file"):
        load_rollouts(tmp_path / "other.npz")


SMALL = ["--sensors", "angles", "--bins", "10", "--nreps", "1", "--null", "2", "--boot", "2", "--ksg-samples", "300",
         "--ksg-null", "1", "--ksg-boot", "2", "--decoder", "knn", "--decoder-folds", "2", "--decoder-boot", "2",
         "--no-figure", "--quiet"]


def _csv_rows(path) -> list[dict]:
    import csv

    with open(path) as f:
        return [{k: v for k, v in row.items() if k != "seconds"} for row in csv.DictReader(f)]


def test_cli_collects_to_files_and_analyses_them_as_if_collecting(tmp_path):
    from analysis import mi_cli
    from analysis.rollouts_io import load_rollouts

    files = tmp_path / "files"
    assert mi_cli.main(["--collect-only", "--robot", "flex_reacher", "--levels", "0", "3", "--samples", "400",
                        "--envs", "2", "--out", str(files), "--quiet"]) == 0
    paths = [files / "rollouts_flex_reacher_flex0.npz", files / "rollouts_flex_reacher_flex3.npz"]
    assert sorted(files.iterdir()) == paths  # the rollouts and nothing else
    for level, path in zip((0, 3), paths, strict=True):  # level L's simulation i: seed + L * envs + i
        expected = collect_random_policy("flex_reacher", "stay", level, "both", max_samples=400,
                                                 seed=2 * level, n_envs=2)
        assert_same_rollouts(expected, load_rollouts(path))
    assert mi_cli.main(["--rollouts", *map(str, paths), "--out", str(tmp_path / "from_files"), *SMALL]) == 0
    assert mi_cli.main(["--robot", "flex_reacher", "--levels", "0", "3", "--samples", "400", "--envs", "2",
                        "--out", str(tmp_path / "collected"), *SMALL]) == 0
    rows = _csv_rows(tmp_path / "from_files" / "mi_reacher.csv")
    # 2 levels x 2 targets (end effector, reward) x 3 numbers (binned, KSG, decoder bound)
    assert len(rows) == 2 * 2 * 3 and rows == _csv_rows(tmp_path / "collected" / "mi_reacher.csv")


def test_cli_one_simulation_gives_the_dm_env_collectors_numbers(tmp_path):
    from analysis import mi_cli

    argv = ["--robot", "flex_thrower", "--levels", "2", "--samples", "400", *SMALL]
    assert mi_cli.main([*argv, "--envs", "1", "--out", str(tmp_path / "batched")]) == 0
    assert mi_cli.main([*argv, "--collector", "dm_env", "--out", str(tmp_path / "dm_env")]) == 0
    rows = _csv_rows(tmp_path / "batched" / "mi_thrower.csv")
    assert rows and rows == _csv_rows(tmp_path / "dm_env" / "mi_thrower.csv")


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """Small rollouts files: reacher levels 0 and 1, the reacher at level 0 again, the ant at level 0, and the
    reacher with sensors "angles"."""
    from analysis.rollouts_io import save_rollouts

    out = tmp_path_factory.mktemp("saved")
    made = {}
    for name, (domain, task, level, sensors) in {
            "r0": ("flex_reacher", "stay", 0, "both"), "r1": ("flex_reacher", "stay", 1, "both"),
            "r0_again": ("flex_reacher", "stay", 0, "both"), "a0": ("flex_ant", "walk", 0, "both"),
            "angles": ("flex_reacher", "stay", 0, "angles")}.items():
        data = collect_random_policy(domain, task, level, sensors, episodes=2, n_envs=2)
        made[name] = save_rollouts(data, out / name)
    (out / "junk.npz").write_bytes(b"junk")
    made["junk"] = str(out / "junk.npz")
    return made


BAD_FILES = [  # (files, extra arguments, what the error line must say)
    (["missing"], [], "does not exist"),
    (["junk"], [], "is not a rollouts file"),
    (["angles"], [], "was collected with sensors 'angles'; the analysis needs sensors 'both'"),
    (["r0", "r0_again"], [], "both hold flex_reacher level 0"),
    (["r0", "r1", "a0"], [], "every robot needs the same levels; the files hold flex_reacher levels 0 1; flex_ant "
                             "levels 0"),
    (["r0"], ["--levels", "0"], "the files give the robots, tasks and levels; drop --levels"),
    (["r0"], ["--collect-only"], "not allowed with --collect-only"),
]


@pytest.mark.parametrize(("files", "extra", "message"), BAD_FILES)
def test_cli_refuses_bad_rollouts_files(files, extra, message, saved, tmp_path, capsys):
    from analysis import mi_cli

    out = tmp_path / "out"
    paths = [saved.get(name, str(tmp_path / f"{name}.npz")) for name in files]
    with pytest.raises(SystemExit) as e:
        mi_cli.main(["--rollouts", *paths, *extra, "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.splitlines()
    assert e.value.code == 2 and err[-1].startswith("flexsuite-mi: error: argument --rollouts: ")
    assert message in err[-1] and not any("Traceback" in line for line in err)
    assert not out.exists()


def test_cli_never_overwrites_rollouts_and_bounds_the_batched_seeds(tmp_path, capsys):
    from analysis import mi_cli

    out = tmp_path / "out"
    out.mkdir()
    (out / "rollouts_flex_reacher_flex4.npz").write_bytes(b"earlier")
    with pytest.raises(SystemExit) as e:
        mi_cli.main(["--collect-only", "--levels", "4", "--samples", "400", "--out", str(out), "--quiet"])
    assert e.value.code == 2 and "rollouts_flex_reacher_flex4.npz' exists" in capsys.readouterr().err
    assert (out / "rollouts_flex_reacher_flex4.npz").read_bytes() == b"earlier"
    top = 2**32 - 1 - (8 * 2 + 1)  # level 8's second simulation uses seed + 8 * 2 + 1
    argv = ["--collect-only", "--levels", "8", "--samples", "400", "--out", str(tmp_path / "new"), "--quiet"]
    with pytest.raises(SystemExit) as e:
        mi_cli.main([*argv, "--seed", str(top + 1)])
    assert e.value.code == 2 and f"give --seed {top} or less" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()
    assert mi_cli.main([*argv, "--seed", str(top)]) == 0  # the largest seed is taken
    assert (tmp_path / "new" / "rollouts_flex_reacher_flex8.npz").is_file()
