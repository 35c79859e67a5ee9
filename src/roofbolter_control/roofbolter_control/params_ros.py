"""ROS parameter descriptors of the controller parameters, built from the core's table.

Used by the controller node to declare every parameter of its algorithm; importable without a
node (it needs only the ``rcl_interfaces`` message classes), so a test can check that each
declared range is the core's rule (:data:`roofbolter_control.params.PARAMETERS`).

Details: docs/modules.md, ``roofbolter_control.params_ros``.
"""

import math
import sys
from typing import Any, cast, Mapping, Optional, Tuple

from rcl_interfaces.msg import FloatingPointRange
from rcl_interfaces.msg import IntegerRange
from rcl_interfaces.msg import ParameterDescriptor
from roofbolter_control.health import ineso_k1_limit
from roofbolter_control.params import AUTOMATIC_PARAMS
from roofbolter_control.params import describe
from roofbolter_control.params import INTEGER_PARAMS
from roofbolter_control.params import param
from roofbolter_control.params import param_rule

AUTO = 0.0
"""ROS value of ``lambda_max`` / ``ineso_bandwidth_max`` that means the automatic bound (the
core's None)."""
DBL_MAX = sys.float_info.max
INT64_MAX = 2 ** 63 - 1

_H_TEXT = ('Control period h (s) the controller is designed for: the dt of the first step, '
           'the base of the automatic INESO bound and of the plausibility rules of the step '
           "logic; must equal the plant's period (the node refuses to answer a plant with "
           'another); the update itself uses the measurement stamps. Read-only.')


def _design_limit(name: str, params: Optional[Mapping[str, Any]]) -> float:
    """Return the design's upper limit of ``name`` at ``params`` (inf: none computed)."""
    if name == 'k1' and params is not None and 'w01' in params:
        rule = cast(Tuple[float, float, bool, bool, str], param_rule('k1'))   # k1 is numeric
        return ineso_k1_limit(params, rule[1])
    return math.inf


def ros_range(name: str, params: Optional[Mapping[str, Any]] = None) -> Tuple[float, float]:
    """
    Return the closed interval declared for numeric parameter ``name``.

    Parameters
    ----------
    name : str
        A numeric parameter of :data:`roofbolter_control.params.PARAMETERS`.
    params : mapping, optional
        The controller's parameters: the upper end is then also the design limit (see the
        module docstring), e.g. ``k1 <= ineso_k1_limit(params)``.

    Returns
    -------
    tuple of float
        ``(from_value, to_value)``: the core's interval with each open end moved to the
        nearest double inside, each unbounded end at +-DBL_MAX; ``from_value`` 0 (:data:`AUTO`)
        for a parameter that takes the automatic bound.

    Raises
    ------
    ValueError
        ``name`` is not numeric.
    """
    rule = param_rule(name)
    if rule is None:
        raise ValueError('%s has no interval rule' % name)
    lo, hi, lo_open, hi_open = rule[:4]
    if lo_open:
        lo = math.nextafter(lo, math.inf)
    if hi_open:
        hi = math.nextafter(hi, -math.inf)
    lo = max(float(lo), -DBL_MAX)
    hi = min(float(hi), DBL_MAX, _design_limit(name, params))
    if name in AUTOMATIC_PARAMS:
        lo = AUTO
    return lo, hi


def param_description(name: str, params: Optional[Mapping[str, Any]] = None) -> str:
    """
    Return the ROS description of controller parameter ``name``.

    Parameters
    ----------
    name : str
        A parameter of :data:`roofbolter_control.params.PARAMETERS`.
    params : mapping, optional
        The controller's parameters: a design limit at them is stated.

    Returns
    -------
    str
        :func:`roofbolter_control.params.describe` (meaning, unit, paper equation, rule), with
        the node's notes: h is read-only, 0 is the automatic bound.
    """
    text = describe(name)
    if name == 'h':
        text = '%s %s' % (_H_TEXT, text.split('. ', 1)[1])
    if name in AUTOMATIC_PARAMS:
        text += ' ROS: 0 = automatic bound (observers.ineso_bounds).'
    limit = _design_limit(name, params)
    if limit < math.inf:
        text += (' Design limit at the start parameters (h = %r s): <= %.6g (the INESO '
                 'bandwidth at its smallest gain >= sigma / 2, health.ineso_k1_limit).'
                 % (cast(Mapping[str, Any], params)['h'], limit))   # a limit: params given
    return text


def param_descriptor(name: str, value: Any,
                     params: Optional[Mapping[str, Any]] = None) -> ParameterDescriptor:
    """
    Return the descriptor of controller parameter ``name`` (declared with ``value``).

    Parameters
    ----------
    name : str
        A parameter of :data:`roofbolter_control.params.PARAMETERS`.
    value : bool, int, float or str
        The value it is declared with (its ROS type).
    params : mapping, optional
        The controller's parameters: the range and description then state the design
        limit (:func:`ros_range`).

    Returns
    -------
    ParameterDescriptor
        Description (:func:`param_description`), ``read_only`` for h, and for a number the
        range of :func:`ros_range` (an ``IntegerRange`` with step 1 for an integer).
    """
    d = ParameterDescriptor(description=param_description(name, params),
                            read_only=name == 'h')
    if not param(name).numeric or isinstance(value, bool):
        return d
    lo, hi = ros_range(name, params)
    if isinstance(value, int):
        d.integer_range = [IntegerRange(from_value=int(max(math.ceil(lo), -INT64_MAX)),
                                        to_value=int(min(math.floor(hi), INT64_MAX)), step=1)]
    else:
        d.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]
    return d


def ros_value(name: str, value: Any) -> Any:
    """
    Return the ROS value of a core value (None -> :data:`AUTO`, integers as int).

    Parameters
    ----------
    name : str
        The parameter.
    value : object
        The core's value.

    Returns
    -------
    object
        The value to declare.
    """
    if name in AUTOMATIC_PARAMS and value is None:
        return AUTO
    if name in INTEGER_PARAMS:
        return int(value)
    return value


def core_value(name: str, value: Any) -> Any:
    """
    Return the core value of a ROS value (:data:`AUTO` -> None for the automatic bounds).

    Parameters
    ----------
    name : str
        The parameter.
    value : object
        The ROS value.

    Returns
    -------
    object
        The value for the core.
    """
    if name in AUTOMATIC_PARAMS and value == AUTO:
        return None
    return value
