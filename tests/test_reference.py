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
