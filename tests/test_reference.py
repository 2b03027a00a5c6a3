"""The reference of the file formats (docs/reference.md) is generated from the schemas,
and documents every key."""

from conftest import ROOT

from drake_vs.reference import formats, keys, reference_page


def test_every_key_of_every_file_format_is_documented():
    for title, _, schema in formats():
        undocumented = [key.name for key in keys(schema) if not key.meaning]
        assert not undocumented, f"{title}: {undocumented}"


def test_the_reference_page_is_the_generated_one():
    # python -m drake_vs.reference > docs/reference.md
    assert (ROOT / "docs" / "reference.md").read_text() == reference_page()


def test_the_reference_names_units_types_and_defaults():
    scenario = {key.name: key for key in keys(formats()[0][2])}
    assert scenario["camera.pixel_noise"].unit == "px" and scenario["camera.pixel_noise"].default == "0.0"
    assert scenario["simulation.duration"].unit == "s" and scenario["simulation.duration"].type == "float"
    assert scenario["controller.max_acceleration"].unit == "rad/s^2, m/s^2"
    assert scenario["robot"].type == "RobotConfig (optional)" and scenario["robot"].default == "absent"
    assert "controller.vpc.horizon" in scenario  # a law's own section, from its module
    assert "Drake's [ModelDirective]" in scenario["robot.directives"].meaning


def test_the_schema_is_plain_data():
    # What the data means in the systems' types is drake_vs.scenario.quantities; the
    # schema's classes hold the keys, their defaults and their pickling alone.
    import dataclasses

    from drake_vs.reference import formats

    for _, _, schema in formats():
        sections = [schema, *(f.type for f in dataclasses.fields(schema) if dataclasses.is_dataclass(f.type))]
        for section in sections:
            methods = [name for name, value in vars(section).items() if callable(value) and not name.startswith("__")]
            assert not methods, (section.__name__, methods)


def test_every_quantity_has_its_unit_and_a_group_heading_is_no_key_s_meaning():
    found = {f"{title}: {key.name}": key for title, _, schema in formats() for key in keys(schema)}
    units = {
        "camera.latency": "s",
        "controller.partitioned.depth_gain": "m/s",
        "controller.vpc.max_twist": "rad/s, m/s",
        "start.lateral": "fraction",
        "hand_eye_translation_per_deg": "m/deg",
        "intrinsics_error": "fraction",
        "pixel_noise": "px",
        "tasks[].translation": "goal distances",
        "starts": "",  # the poses' own keys carry the units
    }
    for name, unit in units.items():
        matches = [key for label, key in found.items() if label.endswith(f": {name}")]
        assert matches and all(key.unit == unit for key in matches), (name, [key.unit for key in matches])
    # the comment heading a group of fields is not glued onto the first one's meaning
    for name in ("camera.latency", "robot.base_position", "intrinsics_error"):
        assert all(len(key.meaning) < 100 for label, key in found.items() if label.endswith(f": {name}")), name
    from drake_vs.scenario.schema import AUTO_TERMINAL_ERROR

    terminal = next(k.meaning for k in found.values() if k.name == "controller.terminal_error")
    assert f"AUTO_TERMINAL_ERROR ({AUTO_TERMINAL_ERROR:g})" in terminal
