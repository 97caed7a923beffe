"""The smallest serial config, shared by the config tests (test_config.py,
test_config_errors.py): a 100-design serial family, everything else default."""

SERIAL = """\
families:
  serial:
    count: 100
"""
