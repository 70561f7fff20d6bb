"""Named experts: a second expert per task, as a suite axis (``"<task>@<name>"``).

A named expert's cells must use its own demonstrations and its own card's references, carry
its name in task, dataset id and cell id, and leave the shipped expert's cells unchanged.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from bench.core.errors import InputError
from bench.harness import runner
from bench.harness.records import read_records
from bench.harness.suites import PROFILES, SUITES, Suite, Variant

REPO = Path(__file__).resolve().parent.parent
EXPERTS = REPO / "datasets" / "experts"


@pytest.fixture
def named_root(tmp_path, monkeypatch):
    """A copy of the shipped experts plus ``CartPole-v1@copy``: the shipped CartPole weights
    under a card whose expert reference is twice as far above random."""
    from bench.data import tasks

    root = tmp_path / "experts"
    shutil.copytree(EXPERTS, root, ignore=shutil.ignore_patterns("_checkpoints", ".candidates",
                                                                 "named"))
    named = root / "named" / "CartPole-v1" / "copy"
    shutil.copytree(root / "CartPole-v1", named)
    card = json.loads((named / "card.json").read_text())
    refs = card["references"]
    refs["expert"]["mean"] = refs["random"]["mean"] + 2 * (refs["expert"]["mean"]
                                                           - refs["random"]["mean"])
    (named / "card.json").write_text(json.dumps(card))
    monkeypatch.setattr(tasks, "EXPERTS_DIR", root)
    return root


def test_task_names_a_named_expert(named_root):
    from bench.data.tasks import get_task, named_experts

    shipped, named = get_task("CartPole-v1"), get_task("CartPole-v1@copy")
    assert named_experts("CartPole-v1") == ["copy"]
    assert (named.name, named.base, named.expert) == ("CartPole-v1@copy", "CartPole-v1", "copy")
    assert named.expert_dir == named_root / "named" / "CartPole-v1" / "copy"
    assert shipped.expert_dir == named_root / "CartPole-v1"
    assert get_task("CartPole-v1@shipped") == shipped
    assert (shipped.slug, named.slug) == ("cartpole-v1", "cartpole-v1-copy")
    r_random, r_expert = shipped.reference_returns()
    assert named.reference_returns() == (r_random, r_random + 2 * (r_expert - r_random))


@pytest.mark.parametrize("name, message", [
    ("CartPole-v1@nope", "has no named expert 'nope' \\(named experts: copy\\)"),
    ("CartPole-v1@a b", "must be letters, digits"),
    ("Pong-v9@copy", "unknown task 'Pong-v9'"),
])
def test_unknown_named_expert_is_one_line(named_root, name, message):
    from bench.data.tasks import get_task

    with pytest.raises((InputError, KeyError), match=message) as err:
        get_task(name)
    assert "\n" not in str(err.value)


def test_experts_axis_adds_cells_and_keeps_the_shipped_ids(named_root):
    plain = Suite("t-exp", "x", (Variant("bc-single", "BC-Single"),), ("CartPole-v1",),
                  eps=(0.2,), n_pairs=(300,))
    both = Suite("t-exp", "x", (Variant("bc-single", "BC-Single"),), ("CartPole-v1",),
                 eps=(0.2,), n_pairs=(300,), experts=("shipped", "copy"))
    smoke = PROFILES.spec("smoke")
    a, b = plain.cells(smoke), both.cells(smoke)
    assert [c.cell_id for c in a] == [c.cell_id for c in b if c.expert == "shipped"]
    named = [c for c in b if c.expert == "copy"]
    assert len(named) == len(a) and all(c.task == "CartPole-v1@copy" for c in named)
    assert all(c.cell_id.startswith("CartPole-v1@copy-") for c in named)
    assert runner.parse_filter("expert=copy")(named[0])
    assert not runner.parse_filter("expert=copy")(a[0])
    from bench.harness.cells import dataset_id

    assert dataset_id(named[0]) != dataset_id(a[0])
    assert "cartpolev1-copy-" in dataset_id(named[0])


def test_task_names_spell_the_shipped_expert_one_way(named_root):
    """``"<task>@shipped"`` is the plain task everywhere: the same cells, ids and expert."""
    from bench.core.task_names import base_task, split_task_name, task_name

    assert split_task_name("Hopper-v4") == split_task_name("Hopper-v4@shipped") == (
        "Hopper-v4", "shipped")
    assert split_task_name("Hopper-v4@sb3-default") == ("Hopper-v4", "sb3-default")
    assert base_task("Hopper-v4@sb3-default") == "Hopper-v4"
    assert (task_name("Hopper-v4"), task_name("Hopper-v4", "copy")) == ("Hopper-v4",
                                                                        "Hopper-v4@copy")
    smoke = PROFILES.spec("smoke")
    rows = (Variant("bc-single", "BC-Single"),)
    plain = Suite("t-exp", "x", rows, ("CartPole-v1",), eps=(0.2,), n_pairs=(300,))
    spelled = Suite("t-exp", "x", rows, ("CartPole-v1@shipped",), eps=(0.2,), n_pairs=(300,))
    kept = Suite("t-exp", "x", rows, ("CartPole-v1@copy",), eps=(0.2,), n_pairs=(300,))
    assert [c.cell_id for c in spelled.cells(smoke)] == [c.cell_id for c in plain.cells(smoke)]
    assert {c.expert for c in kept.cells(smoke)} == {"copy"}
    clash = Suite("t-exp", "x", rows, ("CartPole-v1@copy",), eps=(0.2,), n_pairs=(300,),
                  experts=("shipped", "other"))
    with pytest.raises(InputError, match="names its expert 'copy' and the experts axis"):
        clash.cells(smoke)
    from bench.data.tasks import get_task

    with pytest.raises(InputError, match="expert name '' must be"):
        get_task("CartPole-v1@")


def test_named_expert_cells_use_its_card(named_root, tmp_path, monkeypatch):
    """End to end: the named expert's cell is normalised by its own card (the copy's expert
    reference is twice as far from random, so the same returns score half as much)."""
    from bench.data.tasks import get_task

    monkeypatch.setenv("NOISYIL_DATASETS", str(tmp_path / "store"))
    suite = Suite("t-named", "named expert", (Variant("bc-single", "BC-Single"),),
                  ("CartPole-v1",), eps=(0.2,), n_pairs=(300,), default_profile="smoke",
                  experts=("shipped", "copy"))
    SUITES.register(suite.name, suite)
    try:
        runner.main(runner.RunOptions(suite="t-named", profile=None, executor="local", jobs=1,
                                      ray_address=None, filter=None,
                                      results=str(tmp_path / "res"), dry_run=False))
    finally:
        SUITES.unregister(suite.name)
    recs = {r.task: r for r in read_records(tmp_path / "res")}
    assert set(recs) == {"CartPole-v1", "CartPole-v1@copy"}
    named, shipped = recs["CartPole-v1@copy"], recs["CartPole-v1"]
    assert named.status == shipped.status == "ok"
    assert named.dataset["id"] != shipped.dataset["id"]
    task = get_task("CartPole-v1@copy")
    for ret, score in zip(named.returns, named.normalized):
        assert score == pytest.approx(float(task.normalize(ret)))
    # the same weights and seeds: the same demonstrations, the same clone, half the score
    assert named.dataset["checksum"] == shipped.dataset["checksum"]
    assert named.returns == shipped.returns
    r_random, _ = get_task("CartPole-v1").reference_returns()
    for a, b, ret in zip(named.normalized, shipped.normalized, named.returns):
        if ret != r_random:
            assert a == pytest.approx(b / 2)


def test_name_expert_writes_a_named_folder_once(named_root):
    from bench.data import experts
    from bench.data.tasks import get_task, named_experts

    task = get_task("CartPole-v1")
    shipped = experts.file_sha256(task.expert_dir / "policy.pt")
    experts.train_expert(task, seed=1, timesteps=512, run="t1", checkpoint_every=256,
                         select_episodes=2)
    card = experts.name_expert(task, "t1", "weak", n_episodes=2)
    assert card["task"] == "CartPole-v1@weak" and card["expert"] == "weak"
    assert named_experts("CartPole-v1") == ["copy", "weak"]
    assert experts.verify_expert(get_task("CartPole-v1@weak"))["files"] == card["files"]
    assert experts.file_sha256(task.expert_dir / "policy.pt") == shipped  # untouched
    assert not list((named_root / "named" / "CartPole-v1").glob(".*"))  # no stage left
    with pytest.raises(InputError, match="already has a named expert 'weak'"):
        experts.name_expert(task, "t1", "weak", n_episodes=2)
    with pytest.raises(InputError, match="not 'shipped'"):
        experts.name_expert(task, "t1", "shipped", n_episodes=2)
    with pytest.raises(InputError, match="no trained candidate 'nope'"):
        experts.name_expert(task, "nope", "other", n_episodes=2)
    with pytest.raises(InputError, match="unknown --settings 'tuned'"):
        experts.check_train_args(task, seed=0, timesteps=None, run="t2", resume=False,
                                 settings="tuned")
    with pytest.raises(InputError, match="train candidates of the task itself"):
        experts.check_train_args(get_task("CartPole-v1@weak"), seed=0, timesteps=None,
                                 run="t2", resume=False)


def test_sb3_default_settings_are_the_library_defaults():
    """``--settings sb3-default`` passes nothing to PPO: SB3's own defaults apply."""
    from bench.data.expert_configs import ppo_settings

    cfg = ppo_settings("Hopper-v4", "sb3-default")
    assert cfg["ppo"] == {} and cfg["policy_kwargs"] == {} and cfg["normalize"] is False
    assert cfg["n_timesteps"] == 1_000_000
    assert ppo_settings("Hopper-v4") is not cfg


def test_suite_file_experts_key(named_root, tmp_path):
    from bench.harness.suite_files import load_suite_file

    text = ('name = "t-file-exp"\ntasks = ["CartPole-v1"]\nexperts = ["shipped", "copy"]\n'
            'eps = [0.2]\nn_pairs = [300]\n[[variants]]\nmethod = "bc-single"\n')
    path = tmp_path / "s.toml"
    path.write_text(text)
    try:
        suite = load_suite_file(path)
        assert suite.experts == ("shipped", "copy")
        assert {c.task for c in suite.cells(PROFILES.spec("smoke"))} == {
            "CartPole-v1", "CartPole-v1@copy"}
    finally:
        SUITES.unregister("t-file-exp")
    path.write_text(text.replace('"copy"', '"strong"'))
    with pytest.raises(InputError, match="experts: CartPole-v1 has no named expert 'strong'"):
        load_suite_file(path)


@pytest.mark.parametrize("argv, message", [
    (["experts", "promote", "CartPole-v1", "r", "--settings", "sb3-default"],
     "--settings is an option of `bench experts train`"),
    (["experts", "train", "CartPole-v1", "--as", "x"], "--as is an option of"),
])
def test_cli_refuses_options_of_another_action(argv, message, capsys):
    from bench.cli import main

    assert main(argv) != 0
    assert message in capsys.readouterr().err
