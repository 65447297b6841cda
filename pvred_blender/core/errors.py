"""The one error type of the numpy core: its message is a single line meant for the user."""


class PVREDError(ValueError):
    """Bad input (data file, model file, clip, arguments). str(err) names what is wrong."""
