"""The agents package's seams: a Config is checked however it is made, the learner takes its own
hyperparameters, the commands share one error style and show each preset's values, what a resume restores is
one record, and an episode's success is the task's verdict."""

from __future__ import annotations

import dataclasses
import json

import jax
import numpy as np
import pytest

from agents import cli, config, ddpg, evaluate, record, resumable, train
from agents.config import Config, make_config

CFG = make_config("paper", suite="dm_control", domain="cartpole", task="balance", actor_hidden=(16, 8),
                  critic_hidden=(16, 8))


@pytest.mark.parametrize("make", [
    lambda: dataclasses.replace(Config(), tau=2.0),
    lambda: Config(actor_lr=float("nan")),
    lambda: Config.from_dict({**Config().to_dict(), "tau": 2.0}),
    lambda: make_config("paper", tau=2.0),
])
def test_a_config_is_checked_however_it_is_made(make):
    with pytest.raises(ValueError, match=r"--tau must be a finite number in \(0.0, 1.0\], got 2.0|--actor-lr"):
        make()


def test_a_config_of_the_wrong_type_is_refused_when_made():
    with pytest.raises(ValueError, match="config field 'batch_norm' must be true or false, got 1"):
        dataclasses.replace(Config(), batch_norm=1)
    with pytest.raises(ValueError, match="config field 'steps' must be an integer, got 'many'"):
        Config(steps="many")


def test_the_hyperparameters_are_the_configs_learner_fields():
    """DDPGHyperparams is generated from the Config fields of role learner: those values, hashable, and two
    equal ones run the same update."""
    hp = ddpg.DDPGHyperparams.from_config(CFG)
    names = [f.name for f in dataclasses.fields(hp)]
    assert names == list(config.fields_with(config.LEARNER)) and "tau" in names and "batch_size" not in names
    assert all(getattr(hp, n) == getattr(CFG, n) for n in names) and hp.actor_hidden == (16, 8)
    assert hash(hp) == hash(ddpg.DDPGHyperparams.from_config(dataclasses.replace(CFG, steps=7)))
    rng = np.random.default_rng(0)
    batch = ddpg.Batch(*(rng.standard_normal(s).astype(np.float32) for s in ((2, 4, 3), (2, 4, 1), (2, 4))),
                       np.ones((2, 4), np.float32), rng.standard_normal((2, 4, 3)).astype(np.float32))
    a, ma = ddpg.make_update_fn(hp)(ddpg.init(jax.random.PRNGKey(0), 3, 1, hp), batch)
    other = ddpg.DDPGHyperparams.from_config(CFG)
    b, mb = ddpg.make_update_fn(other)(ddpg.init(jax.random.PRNGKey(0), 3, 1, other), batch)
    for x, y in zip(jax.tree_util.tree_leaves((a, ma)), jax.tree_util.tree_leaves((b, mb)), strict=True):
        np.testing.assert_array_equal(x, y)


@dataclasses.dataclass(frozen=True)
class _Wider(Config):
    """A Config with two fields declared as a new one is, by its `setting` alone: an optional learner setting
    with a range (None: off) and a tuple."""

    clip: float | None = config.setting(None, "clip to this norm (none: off)", config.POSITIVE,
                                        roles=(config.OPTIONAL, config.LEARNER))
    widths: tuple[int, ...] = config.setting((1, 2), "some widths")


def test_a_new_field_is_checked_and_read_back_from_its_setting_alone():
    assert _Wider().clip is None and _Wider(clip=2.0).clip == 2.0  # None is "off", not out of range
    with pytest.raises(ValueError, match=r"--clip must be a finite number in \(0.0, inf\), got -1.0"):
        _Wider(clip=-1.0)
    wider = _Wider(widths=(3, 4), clip=0.5)
    back = _Wider.from_dict(json.loads(wider.to_json()))  # config.json's lists read back as the tuples
    assert back.widths == (3, 4) and back == wider


def test_an_update_reports_exactly_the_learners_metrics():
    """`ddpg.METRICS` names what `update` returns (the trainer logs and checks those names only): a metric
    added to one and not the other fails here."""
    hp = ddpg.DDPGHyperparams.from_config(CFG)
    rng = np.random.default_rng(0)
    batch = ddpg.Batch(*(rng.standard_normal(s).astype(np.float32) for s in ((4, 3), (4, 1), (4,))),
                       np.ones(4, np.float32), rng.standard_normal((4, 3)).astype(np.float32))
    _, metrics = ddpg.update(ddpg.init(jax.random.PRNGKey(0), 3, 1, hp), batch, hp)
    assert list(metrics) == list(ddpg.METRICS)


def test_flag_help_shows_each_presets_value():
    text = " ".join(train.build_parser().format_help().split())
    assert "(paper: 0.001, modern: 0.005)" in text  # --tau
    assert "(paper: ou, modern: gaussian)" in text  # --noise
    assert "(default: 64)" in text  # --batch-size, the same in both


@pytest.mark.parametrize(("main", "prog", "argv", "message"), [
    (train.main, "flexsuite-train", ["--steps", "many"], "argument --steps: expected an integer, got 'many'"),
    (train.main, "flexsuite-train", ["--no-such-flag"], "unrecognized arguments: --no-such-flag"),
    (evaluate.main, "flexsuite-eval", ["x", "--episodes", "many"], "argument --episodes: invalid int value"),
    (record.main, "flexsuite-record", [], "the following arguments are required: run_dir"),
    (record.main, "flexsuite-record", ["x", "--episodes", "0"], "--episodes must be >= 1, got 0"),
])
def test_every_command_reports_an_error_in_one_line_with_status_2(main, prog, argv, message, capsys):
    assert main(argv) == cli.EXIT_ERROR == 2
    err = capsys.readouterr().err
    assert err.startswith(f"{prog}: error: ") and message in err and len(err.strip().splitlines()) == 1, err


def test_resumable_parts_save_and_restore_one_record():
    state, other = resumable.TrainerState(step=7, best_return=-3.5, done=True), resumable.TrainerState()
    box = {"rng": {"s": 1}, "a": np.arange(3)}
    got = {}
    parts = [*resumable.counter_parts(state),
             resumable.Part(("rng", "act"), lambda: box["rng"], lambda v: got.update(r=v)),
             resumable.Part(("agent",), lambda: {"x": box["a"]}, lambda v: got.update(a=v), array=True)]
    arrays, meta = resumable.save(parts)
    assert meta["step"] == 7 and meta["best_return"] == -3.5 and meta["rng"] == {"act": {"s": 1}}
    assert json.loads(json.dumps(meta)) == meta and set(arrays) == {"agent"}
    resumable.restore([*resumable.counter_parts(other), *parts[-2:]], arrays, meta)
    assert other == state and got["r"] == {"s": 1} and np.array_equal(got["a"]["x"], np.arange(3))


def test_episode_success_asks_the_task_or_says_none():
    from agents.policy import episode_success

    class Task:
        def success(self, physics):
            return physics == "at goal"

    env = type("Env", (), {"task": Task(), "physics": "at goal"})()
    assert episode_success(env) is True
    env.physics = "elsewhere"
    assert episode_success(env) is False
    assert episode_success(type("Env", (), {"task": object(), "physics": None})()) is None  # dm_control's
