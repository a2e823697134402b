"""``swarm_jax.cli.help``: the config part of the apps' ``--help`` on composed configs (the
pages themselves, as printed, are checked in ``tests/test_packaging.py``)."""

import dataclasses
import re

import pytest

from swarm_jax import config as C
from swarm_jax import maps as MP
from swarm_jax import scenarios as S
from swarm_jax.cli.help import config_help, family_fields

FAMILIES = [*S.PAPER_CASES, *S.FAMILIES, *MP.MAP_FAMILIES, "custom"]


def _help(config_name: str, *overrides: str) -> str:
    cfg = C.compose(config_name, *overrides, return_hydra_config=True)
    return config_help(cfg).replace("$$", "$")


def test_every_scenario_field_is_read_by_some_family_and_only_known_fields_are_named():
    names = [f.name for f in dataclasses.fields(C.ScenarioConfig)]
    seen = set()
    for family in FAMILIES:
        fields = family_fields(family)
        assert set(fields) <= set(names) and {"name", "family", "count"} <= set(fields)
        seen |= set(fields)
    assert seen == set(names)
    spec = {f.name for f in dataclasses.fields(S.ScenarioSpec)}
    assert set(family_fields("u_trap")) >= spec - {"family"}
    for family in MP.MAP_FAMILIES:  # what a large-scene family reads is in its spec
        assert set(family_fields(family)) - {"name", "count", "seed", "index",
                                             "start_jitter", "target_velocity"} <= {
            f.name for f in dataclasses.fields(MP.MapSpec)}
    assert family_fields("someone_elses") is None


@pytest.mark.parametrize("family, shown, hidden", [
    ("forest", ["tree_spacing=40.0", "size=[1200.0, 800.0]"], ["maze_cell", "mouth_width"]),
    ("u_trap", ["mouth_width=[90.0, 140.0]", "clutter_box=140.0"], ["tree_spacing", "image"]),
    ("paper_wall", ["rotation=null", "start_jitter=0.0"], ["n_robots", "mouth_width"]),
])
def test_the_scenario_section_holds_what_its_family_reads(family, shown, hidden):
    text = _help("sim", f"scenario={family}")
    head, section = text.split(f"== scenario: what the family {family} reads ==")
    for pair in shown:
        assert pair in section and pair not in head
    for key in hidden:
        assert f"{key}=" not in text
    assert "gains:  k_tp=2.8" in head and "sim:" in head  # the groups, one paragraph each


def test_a_study_shows_what_each_of_its_scenarios_sets_once():
    text = _help("swarm_sweep")
    assert "{name: u_trap, family: u_trap, count: 63}" in text
    assert text.count("mouth_width") == 0 and text.count("u_trap, count") == 1
    assert "readings=[{name: limited, limits: paper}" in text
    assert "cpu_devices=${swarm_jax.cores:}" in text  # as written, not resolved
    assert all(len(line) <= 100 for line in text.splitlines())


def test_a_long_list_shows_its_names_and_where_to_see_it_in_full():
    text = _help("swarm_sweep", "sweep=interpretations")
    assert "readings=[paper_literal, literal_no_rotation," in text
    assert re.search(r"\(\d\d items, in full: --cfg job -p sweep\.readings\)", text)
    assert "overrides:" not in text
