"""The serve config's [realtime] section is checked when it is loaded, not when it is applied."""

from __future__ import annotations

import pytest

from rthshil.base.config import ConfigError, from_mapping
from rthshil.rsi.settings import RealtimeSection, load_serve_config


@pytest.mark.parametrize("section, match", [
    ({"priority": 0}, "realtime.priority"), ({"priority": 100}, "realtime.priority"),
    ({"priority": -80}, "realtime.priority"), ({"priority": 80.5}, "priority"), ({"priority": True}, "priority"),
    ({"cpus": [-1]}, "realtime.cpus"), ({"cpus": []}, "realtime.cpus"), ({"cpus": [0, "3"]}, "cpus"),
    ({"lock_memory": "yes"}, "lock_memory"), ({"prority": 80}, "did you mean 'priority'"),
])
def test_a_bad_realtime_setting_is_refused_in_one_line(section, match):
    with pytest.raises(ConfigError, match=match):
        from_mapping(RealtimeSection, section, "realtime")


def test_the_shipped_settings_and_the_defaults_load():
    assert from_mapping(RealtimeSection, {"priority": 80, "cpus": [3], "lock_memory": True}, "realtime").priority == 80
    assert RealtimeSection() == RealtimeSection(None, None, False)


def test_a_serve_config_with_priority_zero_stops_at_loading(tmp_path):
    path = tmp_path / "cell.toml"
    path.write_text("[realtime]\npriority = 0\n")
    with pytest.raises(ConfigError, match="realtime.priority"):
        load_serve_config(path)
