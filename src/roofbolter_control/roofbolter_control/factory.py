"""Build a controller by name: :func:`make_controller`."""

from typing import Any, Dict, Optional, Tuple, Type

from roofbolter_control.base import Controller
from roofbolter_control.errors import ControllerParameterError
from roofbolter_control.presets import preset_params
from roofbolter_control.registry import controller_class


def make_controller(name: str, params: Optional[Dict[str, Any]] = None,
                    preset: str = 'hydraulic', plant: Any = None) -> Controller:
    """
    Build controller ``name`` from ``preset``, with ``params`` overriding it.

    Parameters
    ----------
    name : str
        A name of :data:`roofbolter_control.registry.CONTROLLER_NAMES`.
    params : dict or None
        Parameter name -> value replacing the preset's (units of
        :data:`roofbolter_control.params.PARAMETERS`).
    preset : str
        'hydraulic' (the paper's design scaled to ``plant``) or 'paper' (the paper's values,
        in its units).
    plant : NominalPlant, mapping, object or None
        The nominal plant the hydraulic preset is designed from
        (:class:`~roofbolter_control.nominal.NominalPlant`, a dict or an object with its fields,
        e.g. ``roofbolter_plant`` HydraulicParams); None: :meth:`NominalPlant.default`.

    Returns
    -------
    Controller
        The controller, reset (it starts at the first measurement).

    Raises
    ------
    UnknownControllerError
        ``name`` is not registered.
    ControllerParameterError
        A parameter is unknown for this controller or breaks its rule.
    PresetError
        ``preset`` is unknown.
    NominalPlantError
        The nominal plant lacks a field or has a bad one.
    """
    cls, base = _start_values(name, params, preset, plant)
    return cls(base)


def _start_values(name: str, params: Optional[Dict[str, Any]], preset: str,
                  plant: Any) -> Tuple[Type[Controller], Dict[str, Any]]:
    """Return the class of ``name`` and its preset's parameters updated by ``params``."""
    cls = controller_class(name)
    base = preset_params(name, preset, plant)
    if params:
        unknown = sorted(set(params) - set(cls.param_names()))
        if unknown:
            raise ControllerParameterError(
                'unknown parameter %s for %s; valid: %s'
                % (', '.join(repr(u) for u in unknown), name, ', '.join(cls.param_names())))
        base.update(params)
    return cls, base


def controller_params(name: str, params: Optional[Dict[str, Any]] = None,
                      preset: str = 'hydraulic', plant: Any = None) -> Dict[str, Any]:
    """
    Return the parameters :func:`make_controller` would build controller ``name`` with.

    The same preset and the same validation (:func:`validate_params`), without
    building the core: ``controller_params(...) == make_controller(...).params``.

    Parameters
    ----------
    name, params, preset, plant
        As for :func:`make_controller`.

    Returns
    -------
    dict
        Parameter name -> checked value.

    Raises
    ------
    UnknownControllerError, ControllerParameterError, PresetError, NominalPlantError
        As :func:`make_controller`.
    """
    _, base = _start_values(name, params, preset, plant)
    return validate_params(name, base)


def validate_params(name: str, params: Dict[str, Any],
                    changes: Optional[Dict[str, Any]] = None) -> Dict[str, Any]:
    """
    Check controller ``name``'s parameters as its constructor and ``set_params`` do.

    The core's one validation (``Controller._validate``: each value's rule, the relations,
    the design limits) run on a core that is not built.

    Parameters
    ----------
    name : str
        A name of :data:`roofbolter_control.registry.CONTROLLER_NAMES`.
    params : dict
        Every parameter (units of :data:`roofbolter_control.params.PARAMETERS`).
    changes : dict, optional
        The parameters to change (checked one by one; the relations on the whole), as
        ``set_params(**changes)`` on a controller holding ``params`` checks them; None:
        every parameter is checked, as the constructor does.

    Returns
    -------
    dict
        The complete, checked parameter dictionary.

    Raises
    ------
    ControllerParameterError
        A name is unknown or missing, or a value breaks its rule.
    """
    cls = controller_class(name)
    blank = cls.__new__(cls)            # the rules only: nothing is built
    blank._params = {} if changes is None else dict(params)
    return blank._validate(dict(params if changes is None else changes), complete=True)
