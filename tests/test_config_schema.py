"""Typed configs: unknown keys and wrong types fail naming the dotted key."""

from dataclasses import dataclass, field
from typing import List, Literal, Optional, Tuple

import pytest

from cornerpoint3d.config_schema import from_dict, load_yaml, to_dict
from cornerpoint3d.errors import ConfigError


@dataclass
class Inner:
    channels: int = 16
    kind: Literal["a", "b"] = "a"
    sizes: Tuple[float, float, float] = (0.1, 0.1, 0.15)

    def __post_init__(self):
        if self.channels <= 0:
            raise ValueError("channels must be positive")


@dataclass
class Outer:
    name: str = "x"
    lr: float = 1e-3
    inner: Inner = field(default_factory=Inner)
    layers: List[int] = field(default_factory=lambda: [1, 2])
    extra: Optional[Inner] = None


def test_defaults_and_round_trip():
    cfg = from_dict(Outer, {"inner": {"channels": 32}, "lr": 1})
    assert cfg.inner.channels == 32 and cfg.lr == 1.0 and isinstance(cfg.lr, float)
    assert from_dict(Outer, to_dict(cfg)) == cfg


@pytest.mark.parametrize("data, message", [
    ({"inner": {"chanels": 3}}, "unknown key 'inner.chanels'"),
    ({"lr": "fast"}, "'lr' must be a number"),
    ({"inner": {"kind": "c"}}, "'inner.kind' must be one of"),
    ({"inner": {"sizes": [1, 2]}}, "'inner.sizes' must have 3 elements"),
    ({"layers": [1, "2"]}, "'layers\\[1\\]' must be an integer"),
    ({"inner": {"channels": 0}}, "channels must be positive"),
    ({"inner": {"channels": True}}, "'inner.channels' must be an integer"),
])
def test_errors_name_the_key(data, message):
    with pytest.raises(ConfigError, match=message):
        from_dict(Outer, data)


def test_yaml_errors_name_the_file(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("inner:\n  channels: [1\n")
    with pytest.raises(ConfigError, match="c.yaml"):
        load_yaml(Outer, p)
    p.write_text("inner:\n  bogus: 1\n")
    with pytest.raises(ConfigError, match="c.yaml: unknown key 'inner.bogus'"):
        load_yaml(Outer, p)
