"""Pure-Python control core of the roofbolter rotary speed controllers (no rclpy).

SMC-INESO (Sections 3-4 of the paper) and its eight comparison controllers. Build one with
:func:`roofbolter_control.factory.make_controller` (re-exported here); the names and paper
labels are :mod:`roofbolter_control.registry`, the parameters (meaning, unit, equation, rule)
:mod:`roofbolter_control.params`, the design plant :class:`roofbolter_control.nominal.
NominalPlant`.
"""

from roofbolter_control.base import COMPONENT_KEYS
from roofbolter_control.base import Controller
from roofbolter_control.errors import ControllerError
from roofbolter_control.errors import ControllerParameterError
from roofbolter_control.errors import NominalPlantError
from roofbolter_control.errors import UnknownControllerError
from roofbolter_control.factory import make_controller
from roofbolter_control.nominal import NominalPlant
from roofbolter_control.registry import CONTROLLER_NAMES
from roofbolter_control.registry import CONTROLLERS
from roofbolter_control.registry import PAPER_LABELS

__all__ = ['COMPONENT_KEYS', 'CONTROLLERS', 'CONTROLLER_NAMES', 'Controller', 'ControllerError',
           'ControllerParameterError', 'NominalPlant', 'NominalPlantError', 'PAPER_LABELS',
           'UnknownControllerError', 'make_controller']
