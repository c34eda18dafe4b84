"""The node's one parameter table (coopdiff_ros.parameters) against the places that list parameters:
the installed config/anticipator.yaml, the launch file's arguments and docs/reference.md's table."""

import importlib.util
import re
from pathlib import Path

import pytest
import yaml

from coopdiff_ros.parameters import BY_NAME, PARAMETERS, RUNTIME_PARAMETERS

pytestmark = pytest.mark.unit

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "coopdiff_ros"


def reference_rows() -> dict[str, list[str]]:
    """docs/reference.md's node parameter table: name -> [type, default, range, meaning]."""
    text = (REPO / "docs" / "reference.md").read_text()
    section = text[text.index("## 3. Node parameters"):text.index("## 4. Diagnostics")]
    rows = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 5 and cells[0].startswith("`"):
            rows[cells[0].strip("`")] = cells[1:]
    return rows


def test_the_table_is_well_formed():
    assert len(BY_NAME) == len(PARAMETERS)
    for p in PARAMETERS:
        assert p.description and (p.low is None) == (p.high is None), p.name
        if p.low is not None:
            assert p.low <= p.default <= p.high, p.name
        if p.choices:
            assert p.default in p.choices, p.name
    assert "num_samples" in RUNTIME_PARAMETERS and "checkpoint" not in RUNTIME_PARAMETERS


def test_the_yaml_file_sets_every_parameter_to_its_default():
    config = yaml.safe_load((PACKAGE / "config" / "anticipator.yaml").read_text())["/**"]["ros__parameters"]
    assert set(config) == set(BY_NAME)
    for name, value in config.items():
        assert value == BY_NAME[name].default and type(value) is type(BY_NAME[name].default), name
    # a comment marks each run-time parameter, and only those
    text = (PACKAGE / "config" / "anticipator.yaml").read_text()
    marked = {m.group(1) for m in re.finditer(r"^\s+(\w+):.*# run-time", text, re.M)}
    assert marked == set(RUNTIME_PARAMETERS)


def test_the_reference_table_agrees_with_the_table():
    rows = reference_rows()
    assert list(rows) == [p.name for p in PARAMETERS]
    for p in PARAMETERS:
        kind, default, span, _ = rows[p.name]
        assert kind == p.type_name, p.name
        documented = "" if default == '`""`' else yaml.safe_load(default.strip("`"))
        assert documented == p.default, p.name
        if p.low is not None:
            low, high = (float(x) for x in span.split(".."))
            assert (low, high) == (p.low, p.high), p.name
        elif p.choices:
            assert [c.strip("` ") for c in span.split(",")] == list(p.choices), p.name
        else:
            assert span == "—", p.name
    text = (REPO / "docs" / "reference.md").read_text()
    listed = re.search(r"\*\*Run-time\*\* parameters \(([^)]*)\)", text).group(1)
    assert set(re.findall(r"`(\w+)`", listed)) == set(RUNTIME_PARAMETERS)


def test_the_launch_file_offers_every_parameter_as_an_argument():
    pytest.importorskip("launch_ros", reason="ROS 2 launch is installed from ../shared/ros2_tools (not on PyPI)")
    spec = importlib.util.spec_from_file_location("anticipator_launch", PACKAGE / "launch" / "anticipator.launch.py")
    launch_file = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(launch_file)
    arguments = {a.name for a in launch_file.parameter_arguments()}
    assert set(BY_NAME) <= arguments
    assert launch_file.as_type(float, "rate", "2.5") == 2.5
    with pytest.raises(ValueError, match="launch argument num_samples: expected int, got 'many'"):
        launch_file.as_type(int, "num_samples", "many")
