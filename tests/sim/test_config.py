import pytest

from acorn.errors import ConfigError
from acorn.sim import SimConfig


def test_defaults_are_the_documented_ones():
    config = SimConfig()
    assert (config.image_height, config.image_width) == (480, 640)
    assert config.max_steps == 400
    assert config.end_on_success is True
    assert config.render_quality == "fast"
    assert config.render_images is True


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("image_height", 0, "image_height"),
        ("image_width", -640, "image_width"),
        ("image_width", 640.0, "image_width must be an int"),
        ("image_height", 5000, "image_height"),
        ("max_steps", 0, "max_steps"),
        ("max_steps", True, "max_steps"),
        ("end_on_success", 1, "end_on_success must be a bool"),
        ("render_images", "yes", "render_images must be a bool"),
        ("render_quality", "pretty", "fast, original"),
        ("image_period", 0, "image_period must be a positive int"),
        ("image_period", 2.0, "image_period must be a positive int"),
    ],
)
def test_invalid_field_raises_config_error_naming_it(field, value, match):
    with pytest.raises(ConfigError, match=match):
        SimConfig(**{field: value})


def test_config_is_frozen():
    config = SimConfig()
    with pytest.raises(AttributeError):
        config.max_steps = 10  # type: ignore[misc]
