"""The schema reference (``fpfm schema``, docs/experiments.md) against pydantic's own JSON schema
of the models, and the committed document against the models."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest

from fpfm_cli.config import Experiment
from fpfm_cli.experiment import controllers, schema_doc

DOCS = Path(__file__).resolve().parents[2] / "docs"


def _json_paths(node: dict[str, Any], defs: dict[str, Any], prefix: tuple[str, ...]) -> dict:
    """Every property path of a JSON schema (``$ref``, ``anyOf``/``oneOf``, ``items``, mapping
    values as ``<name>``), with its schema: a second reading of the models."""
    if "$ref" in node:
        node = {
            **defs[node["$ref"].rsplit("/", 1)[-1]],
            **{k: v for k, v in node.items() if k != "$ref"},
        }
    out: dict[tuple[str, ...], dict] = {}
    for key, sub in node.get("properties", {}).items():
        out[(*prefix, key)] = sub
        out |= _json_paths(sub, defs, (*prefix, key))
    for alternative in node.get("anyOf", []) + node.get("oneOf", []):
        out |= _json_paths(alternative, defs, prefix)
    if isinstance(node.get("items"), dict):
        out |= _json_paths(node["items"], defs, prefix)
    for item in node.get("prefixItems", []):
        out |= _json_paths(item, defs, prefix)
    if isinstance(node.get("additionalProperties"), dict):
        out |= _json_paths(node["additionalProperties"], defs, (*prefix, schema_doc.NAME))
    return out


@pytest.fixture(scope="module")
def json_paths() -> dict:
    """The experiment's paths and, under ``controller``, those of each built-in controller's
    own settings model (its registry entry's)."""
    schema = Experiment.model_json_schema(by_alias=True)
    paths = _json_paths(schema, schema["$defs"], ())
    for entry in controllers.CONTROLLERS.values():
        own = controllers.settings_model(entry).model_json_schema(by_alias=True)
        paths |= _json_paths(own, own.get("$defs", {}), ("controller",))
    return paths


def test_every_key_of_the_models_is_in_the_reference(json_paths) -> None:
    assert {k.parts for k in schema_doc.every_key()} == set(json_paths)


def test_every_key_has_a_description() -> None:
    missing = [
        k.path for k in schema_doc.every_key() if not k.description and not k.path.endswith(".type")
    ]
    assert not missing, f"fields without a description: {missing}"


def test_defaults_match_the_json_schema(json_paths) -> None:
    checked = 0
    for key in schema_doc.every_key():
        default = json_paths[key.parts].get("default")
        if isinstance(default, int | float) and not isinstance(default, bool):
            assert math.isclose(float(key.default), default), key.path
            checked += 1
        elif isinstance(default, str) and default:
            assert key.default == default, key.path
            checked += 1
        elif "default" not in json_paths[key.parts] and key.parts[-1] != "pose":
            assert key.default in ("required", "(section)", "[]"), key.path
    assert checked > 40


def test_lookup_ignores_list_indices_and_finds_sections() -> None:
    assert [k.variant for k in schema_doc.lookup("world.obstacles[0].center")] == ["circle", "box"]
    section = schema_doc.lookup("lidar")
    assert {k.path for k in section} == {"lidar"} | {
        f"lidar.{f}" for f in Experiment.model_fields["lidar"].annotation.model_fields
    }  # type: ignore[union-attr]
    assert schema_doc.lookup("controller.fis.inputs.d_obs.universe")[0].type == "[number, number]"
    assert schema_doc.lookup("no.such.key") == []


def test_docs_experiments_md_is_current() -> None:
    committed = (DOCS / "experiments.md").read_text(encoding="utf-8")
    assert committed == schema_doc.markdown(), (
        "docs/experiments.md is out of date: run `python tools/gen_experiments_doc.py` and commit"
        " docs/experiments.md and docs/img/"
    )


@pytest.mark.parametrize("shape", schema_doc.FORMATION_SHAPES)
def test_every_formation_shape_has_its_picture(shape: str) -> None:
    picture = schema_doc.FORMATION_PICTURE.format(shape=shape)
    assert f"]({picture})" in schema_doc.markdown()
    assert (DOCS / picture).read_bytes().startswith(b"\x89PNG"), (
        f"docs/{picture} missing: run `python tools/gen_experiments_doc.py`"
    )


def test_schema_command_prints_one_key_and_every_key(cli) -> None:
    one = cli("schema", "controller.r_obs")
    assert one.exit_code == 0, one.output
    assert one.output.splitlines()[:4] == [
        "controller.r_obs  (kind: fis, fixed, fis_no_target, fis_no_obstacle, fis_no_neighbour)",
        "  type:    a number > 0",
        "  default: 0.3",
        "  units:   m",
    ]
    every = cli("schema")
    printed = {line for line in every.output.splitlines() if line and not line.startswith(" ")}
    assert {k.path for k in schema_doc.every_key()} <= {line.split("  (")[0] for line in printed}


def test_schema_command_unknown_key(cli) -> None:
    result = cli("schema", "controller.r_ob")
    assert result.exit_code == 2
    assert result.output.startswith("error: controller.r_ob: no such key")
    assert "did you mean 'controller.r_obs'?" in result.output


def test_an_outputs_universe_is_not_described_as_clipping_inputs_only(cli) -> None:
    result = cli("schema", "controller.fis.outputs.<name>.universe")
    assert result.exit_code == 0, result.output
    text = " ".join(result.output.split())
    assert "an output is a centroid within it" in text
