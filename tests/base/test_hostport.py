"""rthshil.hostport: HOST:PORT on every command line, parsed once."""

import pytest

from rthshil.base.config import ConfigError
from rthshil.base.hostport import parse_host_port


@pytest.mark.parametrize("text, default, expected", [
    ("10.0.0.2:49152", None, ("10.0.0.2", 49152)),
    ("localhost", 49152, ("localhost", 49152)),
    ("[::1]:6000", None, ("::1", 6000)),
    ("::1", 7, ("::1", 7)),
    ("127.0.0.1:0", None, ("127.0.0.1", 0)),
])
def test_addresses(text, default, expected):
    assert parse_host_port(text, default) == expected


@pytest.mark.parametrize("text, default, message", [
    ("10.0.0.2", None, "takes HOST:PORT"),
    ("host:99999", None, "outside 0..65535"),
    ("host:http", None, "not a port number"),
    (":49152", None, "no host"),
])
def test_bad_addresses_name_the_option(text, default, message):
    with pytest.raises(ConfigError, match=message) as err:
        parse_host_port(text, default, "--server")
    assert str(err.value).startswith("--server")
