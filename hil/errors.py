"""The error every layer raises for a bad value; the CLI turns it into exit code 2."""


class ConfigError(ValueError):
    """A bad scenario, option, spec or descriptor value; the message names it."""
