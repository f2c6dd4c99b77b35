"""The exact messages a bad experiment file gets, with the real stages' params: each names the
file, the table and the key, says what the value must be and shows what it was; a misspelt key,
table or ``extends`` target gets the nearest valid name; a stage's key written at the top level
is told which table it belongs in."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from pipeline.errors import ParamError
from pipeline.experiment import TOP_LEVEL_KEYS, load_experiment, registry
from stages.validate_field import ValidateFieldParams


def _write(d: Path, name: str, text: str) -> Path:
    p = d / f"{name}.toml"
    p.write_text(text)
    return p.resolve()


def _message(path: Path) -> str:
    with pytest.raises(ParamError) as info:
        load_experiment(str(path))
    return str(info.value)


def test_a_value_of_the_wrong_type(tmp_path):
    path = _write(tmp_path, "bad", '[validate_field]\ncycles = "many"\n')
    assert _message(path) == (f"{path}: table [validate_field]: key 'cycles' must be an integer in [1, 1000], "
                              f"got 'many' (str)")


def test_a_number_where_a_bool_is_declared_is_refused_not_converted(tmp_path):
    path = _write(tmp_path, "bad", "[validate_field]\nmodel_errors = 1\n")
    assert _message(path) == f"{path}: table [validate_field]: key 'model_errors' must be true or false, got 1 (int)"


def test_a_value_out_of_range(tmp_path):
    path = _write(tmp_path, "bad", "[validate_field]\nperturbation_fraction = 1.5\n")
    assert _message(path) == (f"{path}: table [validate_field]: key 'perturbation_fraction' must be a number in "
                              f"(0, 1], got 1.5 (float)")


def test_an_item_of_an_array_out_of_range_names_its_index(tmp_path):
    path = _write(tmp_path, "bad", "[validate_field]\npush_phases = [0.25, 1.0]\n")
    assert _message(path) == (f"{path}: table [validate_field]: key 'push_phases[1]' must be a number in [0, 1), "
                              f"got 1.0 (float)")


def test_a_value_out_of_range_in_a_nested_table_names_that_table(tmp_path):
    path = _write(tmp_path, "bad", "[optimise.thesis_ch5]\ncutoff_rad_s = 0\n")
    assert _message(path) == (f"{path}: table [optimise.thesis_ch5]: key 'cutoff_rad_s' must be a number > 0, "
                              f"got 0 (int)")


def test_a_choice_that_is_not_one_lists_the_choices(tmp_path):
    path = _write(tmp_path, "bad", '[reduce]\nvariables = "angle"\n')
    assert _message(path) == (f"{path}: table [reduce]: key 'variables' must be one of 'angles', 'state', "
                              f"got 'angle' (str)")


def test_a_rule_across_keys_names_the_key_it_blames(tmp_path):
    path = _write(tmp_path, "bad", "[import]\nsamples_per_cycle = 40\nharmonics = 20\n")
    assert _message(path) == (f"{path}: table [import]: key 'harmonics' must be < samples_per_cycle / 2 = 20, "
                              f"got 20 (int)")


def test_a_misspelt_key_suggests_the_nearest(tmp_path):
    path = _write(tmp_path, "typo", "[validate_field]\ncycle = 12\n")
    keys = ", ".join(f.name for f in dataclasses.fields(ValidateFieldParams))
    assert _message(path) == (f"{path}: table [validate_field]: unknown key 'cycle'; valid keys: {keys} "
                              f"(did you mean 'cycles'?)")


def test_a_misspelt_extends_target_suggests_the_nearest_experiment(tmp_path):
    _write(tmp_path, "quick-base", 'description = "the base"\n')
    child = _write(tmp_path, "quick-child", 'extends = "quick-bse"\n')
    assert _message(child) == (f"{child}: extends 'quick-bse', which is not an experiment; did you mean "
                               f"'quick-base'? (2 experiments in {tmp_path.name}: `pipeline list`)")


def test_a_stage_key_at_the_top_level_says_which_table_it_belongs_in(tmp_path):
    path = _write(tmp_path, "flat", 'robot = "tapdance_large"\n')
    tables = ", ".join(s.name for s in registry())
    assert _message(path) == (f"{path}: unknown top-level key [robot]; valid tables: {tables}; valid top-level "
                              f"keys: {', '.join(TOP_LEVEL_KEYS)} ('robot' is a key of table [optimise]: it "
                              f"belongs in [optimise])")


def test_a_key_of_several_tables_at_the_top_level_names_them_all(tmp_path):
    path = _write(tmp_path, "flat", "cutoff_rad_s = 100.0\nseed = 3\n")
    assert _message(path).endswith("('cutoff_rad_s' is a key of table [optimise.thesis_ch5]: it belongs in "
                                   "[optimise.thesis_ch5])")
    path = _write(tmp_path, "flat", "perturbation_seed = 3\n")
    assert _message(path).endswith("('perturbation_seed' is a key of table [validate_field] or [hybrid_basin] or "
                                   "[track]: it belongs in [validate_field] or [hybrid_basin] or [track])")


def test_a_bad_value_in_an_extended_file_names_the_file_that_set_it(tmp_path):
    base = _write(tmp_path, "base", "[validate_field]\nperturbed_starts = -1\n")
    child = _write(tmp_path, "child", 'extends = "base"\n[validate_field]\ncycles = 3\n')
    assert _message(child) == (f"{base}: table [validate_field]: key 'perturbed_starts' must be an integer ≥ 0, "
                               f"got -1 (int)")


def test_every_bad_key_of_a_table_is_named_one_per_line(tmp_path):
    path = _write(tmp_path, "bad", "[validate_field]\ncycles = 0\nperturbed_starts = -1\n")
    assert _message(path).splitlines() == [
        f"{path}: table [validate_field]: key 'cycles' must be an integer in [1, 1000], got 0 (int)",
        f"{path}: table [validate_field]: key 'perturbed_starts' must be an integer ≥ 0, got -1 (int)"]
