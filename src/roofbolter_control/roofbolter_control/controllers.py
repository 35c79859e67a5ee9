"""Deprecated re-export of the control core's old ``controllers`` module (one merge only).

``controllers.py`` was split (issue 11): :mod:`~roofbolter_control.params` (the parameter
table and rules), :mod:`~roofbolter_control.base` (:class:`Controller`),
:mod:`~roofbolter_control.smc` and :mod:`~roofbolter_control.adrc` (the families),
:mod:`~roofbolter_control.registry` (names, classes, paper labels),
:mod:`~roofbolter_control.factory` (:func:`make_controller`) and
:mod:`~roofbolter_control.errors`. This module only re-exports the names callers in other
packages still import from here; it goes once they import from the new modules. Setting
``MEASUREMENT_BOUND`` here (a test's monkeypatch) sets it in :mod:`roofbolter_control.base`.
"""

import sys
import types

from roofbolter_control import base as _base
from roofbolter_control.adrc import ActiveDisturbanceRejection
from roofbolter_control.adrc import PDImprovedLESO
from roofbolter_control.base import COMPONENT_KEYS
from roofbolter_control.base import Controller
from roofbolter_control.base import MEASUREMENT_BOUND
from roofbolter_control.errors import ControllerError
from roofbolter_control.errors import ControllerParameterError
from roofbolter_control.errors import UnknownControllerError
from roofbolter_control.factory import make_controller
from roofbolter_control.params import INTEGER_PARAMS
from roofbolter_control.params import param_rule
from roofbolter_control.registry import controller_class
from roofbolter_control.registry import CONTROLLERS
from roofbolter_control.smc import AdaptiveSMC
from roofbolter_control.smc import SlidingModeINESO
from roofbolter_control.smc import SlidingModeINESOLinearSurface
from roofbolter_control.smc import SlidingModeINESONoAdaptation
from roofbolter_control.smc import SlidingModeINESOPowerReaching
from roofbolter_control.smc import SlidingModeLESO
from roofbolter_control.smc import SlidingModeNESO

__all__ = ['ActiveDisturbanceRejection', 'AdaptiveSMC', 'COMPONENT_KEYS', 'CONTROLLERS',
           'Controller', 'ControllerError', 'ControllerParameterError', 'INTEGER_PARAMS',
           'MEASUREMENT_BOUND', 'PDImprovedLESO', 'SlidingModeINESO',
           'SlidingModeINESOLinearSurface', 'SlidingModeINESONoAdaptation',
           'SlidingModeINESOPowerReaching', 'SlidingModeLESO', 'SlidingModeNESO',
           'UnknownControllerError', 'controller_class', 'make_controller', 'param_rule']


class _Forwarding(types.ModuleType):
    """This module, forwarding ``MEASUREMENT_BOUND`` to :mod:`roofbolter_control.base`."""

    def __setattr__(self, name, value):
        if name == 'MEASUREMENT_BOUND':
            _base.MEASUREMENT_BOUND = value
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Forwarding
