"""The one list of the controllers: names, classes, paper labels.

:data:`CONTROLLERS` maps each name to its class (fixed options are class attributes of the
subclass, e.g. ``surface``, ``reaching``, ``observer_kind``, ``adaptation``);
:data:`CONTROLLER_NAMES` is the order of the paper (Section 4.1, then 4.2) and
:data:`PAPER_LABELS` their labels in Tables 2-5. Build one with
:func:`roofbolter_control.factory.make_controller`.
"""

from typing import Dict, Tuple, Type

from roofbolter_control.adrc import ActiveDisturbanceRejection
from roofbolter_control.adrc import PDImprovedLESO
from roofbolter_control.base import Controller
from roofbolter_control.errors import UnknownControllerError
from roofbolter_control.smc import AdaptiveSMC
from roofbolter_control.smc import SlidingModeINESO
from roofbolter_control.smc import SlidingModeINESOLinearSurface
from roofbolter_control.smc import SlidingModeINESONoAdaptation
from roofbolter_control.smc import SlidingModeINESOPowerReaching
from roofbolter_control.smc import SlidingModeLESO
from roofbolter_control.smc import SlidingModeNESO

_REGISTRY = (
    # name, class, label of the paper's Tables 2-5
    ('smc_ineso', SlidingModeINESO, 'SMC-INESO'),
    ('smc_ineso_lss', SlidingModeINESOLinearSurface, 'SMC-INESO-LSS'),
    ('smc_ineso_prl', SlidingModeINESOPowerReaching, 'SMC-INESO-PRL'),
    ('smc_ineso_leso', SlidingModeLESO, 'SMC-INESO-LESO'),
    ('smc_ineso_neso', SlidingModeNESO, 'SMC-INESO-NESO'),
    ('smc_ineso_no_al', SlidingModeINESONoAdaptation, 'SMC-INESO/AL'),
    ('asmc', AdaptiveSMC, 'ASMC'),
    ('adrc', ActiveDisturbanceRejection, 'ADRC'),
    ('pd_ileso', PDImprovedLESO, 'PD-ILESO'),
)

#: The controller names, in the paper's order.
CONTROLLER_NAMES: Tuple[str, ...] = tuple(name for name, _, _ in _REGISTRY)
#: Controller name -> class.
CONTROLLERS: Dict[str, Type[Controller]] = {name: cls for name, cls, _ in _REGISTRY}
#: Controller name -> label in the paper's Tables 2-5.
PAPER_LABELS: Dict[str, str] = {name: label for name, _, label in _REGISTRY}


def controller_class(name: str) -> Type[Controller]:
    """
    Return the class registered under ``name``.

    Parameters
    ----------
    name : str
        A name of :data:`CONTROLLER_NAMES`.

    Returns
    -------
    type
        The :class:`~roofbolter_control.base.Controller` subclass.

    Raises
    ------
    UnknownControllerError
        ``name`` is not registered; the message lists the valid names.
    """
    try:
        return CONTROLLERS[name]
    except (KeyError, TypeError):
        raise UnknownControllerError(
            'unknown controller %r; valid names: %s' % (name, ', '.join(CONTROLLERS)))


def paper_label(name: str) -> str:
    """
    Return the paper's label (Tables 2-5) of controller ``name``.

    Parameters
    ----------
    name : str
        A name of :data:`CONTROLLER_NAMES`.

    Returns
    -------
    str
        E.g. 'SMC-INESO/AL' for 'smc_ineso_no_al'.

    Raises
    ------
    UnknownControllerError
        ``name`` is not registered.
    """
    controller_class(name)
    return PAPER_LABELS[name]
