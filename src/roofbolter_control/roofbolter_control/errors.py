"""Errors of the control core (one place, so every module can raise them without cycles)."""


class ControllerError(Exception):
    """Base class of the controller errors."""


class UnknownControllerError(ControllerError, KeyError):
    """The controller name is not in :data:`roofbolter_control.registry.CONTROLLERS`."""

    def __str__(self) -> str:
        return self.args[0] if self.args else ''


class ControllerParameterError(ControllerError, ValueError):
    """A parameter is unknown or breaks its rule; the message names both."""


class NominalPlantError(ControllerError, ValueError):
    """The nominal (design) plant description is missing a field or has a bad value.

    Parameters
    ----------
    message : str
        What is wrong.
    field, source : str, optional
        As the attributes below.

    Attributes
    ----------
    field : str
        The field at fault ('' if the description as a whole is).
    source : str
        The file the description came from ('' if none).
    """

    def __init__(self, message: str, field: str = '', source: str = '') -> None:
        super().__init__(message if not source else '%s [%s]' % (message, source))
        self.field = field
        self.source = source
