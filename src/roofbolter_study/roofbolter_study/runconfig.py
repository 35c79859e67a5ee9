"""One run of a controller on a scenario, described by one typed value: :class:`RunConfig`.

``run_scenario`` (the node graph), ``batch`` (the same lockstep loop in process) and the
nodes' start parameters are made from it: :meth:`RunConfig.resolve` validates it against its
scenario (one place: the scenario file, the plant overrides, the preset for the plant model,
the ``--set`` gains and ``h``, the design plant file) and gives a :class:`ResolvedRun`, whose
:meth:`~ResolvedRun.plant_parameters` and :meth:`~ResolvedRun.controller_parameters` are the
parameters the plant and controller nodes start with (:func:`ros_args` formats them as
``-p name:=value``).
"""

import dataclasses
import os
from typing import Any
from typing import Dict
from typing import List
from typing import Mapping
from typing import Optional
from typing import Tuple
from typing import TYPE_CHECKING

if TYPE_CHECKING:       # imported when used: the launcher's start-up stays short
    from roofbolter_plant.scenario import Scenario

MODES = ('lockstep', 'realtime')
"""The plant's modes: simulated time stepped by the plant, or the wall clock at h."""

INTEGER_NODE_PARAMS = ('seed', 'min_subscribers', 'min_recorders', 'realtime_priority')
"""The nodes' integer start parameters besides the controller's integer gains."""


class PresetMismatchError(ValueError):
    """The controller preset cannot drive the scenario's plant model."""


def resolve_preset(scenario: 'Scenario', preset: Optional[str] = None,
                   force: bool = False) -> str:
    """
    Return the controller preset for ``scenario``: ``preset``, or the scenario's when None.

    Parameters
    ----------
    scenario : Scenario
        The scenario (its ``preset`` and ``model``).
    preset : str, optional
        'hydraulic' or 'paper'; None: the scenario's.
    force : bool
        Allow 'paper' on a hydraulic-model scenario.

    Returns
    -------
    str
        The preset.

    Raises
    ------
    PresetMismatchError
        The preset cannot drive the scenario's plant model, with the one-line reason of
        ``roofbolter_control.presets.check_preset_for_model`` (preset 'hydraulic' on a
        reduced scenario always; 'paper' on a hydraulic one unless ``force``).
    """
    from roofbolter_control.presets import check_preset_for_model
    from roofbolter_control.presets import PresetError
    chosen = scenario.preset if preset is None else preset
    try:
        check_preset_for_model(chosen, scenario.model, force=force)
    except PresetError as err:
        raise PresetMismatchError('scenario %r: %s' % (scenario.name, err)) from err
    return chosen


def typed_params(params: Optional[Mapping[str, Any]]) -> Dict[str, Any]:
    """
    Type ``--set`` values (str) by the YAML 1.2 rules of the scenario files.

    Parameters
    ----------
    params : mapping of str to str or value, optional
        Controller parameter overrides; a str is typed (``'1e-3'`` -> 0.001), other values
        are kept.

    Returns
    -------
    dict
        The typed values, in the order given.

    Raises
    ------
    roofbolter_plant.errors.ParameterError
        A value that cannot be typed (``--set NAME: reason``).
    """
    from roofbolter_plant.errors import ParameterError
    from roofbolter_ros.yamlio import parse_value
    out = {}
    for name, value in (params or {}).items():
        if isinstance(value, str):
            try:
                value = parse_value(value)
            except ValueError as exc:
                raise ParameterError('--set %s: %s' % (name, exc), field=name) from None
        out[name] = value
    return out


def ros_value(name: str, value: Any) -> str:
    """
    Format one node parameter's value for ``-p name:=value`` (a float stays a float).

    Parameters
    ----------
    name : str
        The parameter (an integer parameter of the controller or of
        :data:`INTEGER_NODE_PARAMS` stays an integer).
    value : bool, int, float or str
        The value.

    Returns
    -------
    str
        ``true``/``false``, the integer, ``repr`` of the float, or the text.
    """
    from roofbolter_control.params import INTEGER_PARAMS
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if (name in INTEGER_PARAMS or name in INTEGER_NODE_PARAMS) and isinstance(value, int):
        return str(value)
    if isinstance(value, (int, float)):
        return repr(float(value))
    return str(value)


def ros_args(params: Mapping[str, Any]) -> List[str]:
    """
    Return ``-p name:=value`` for each of ``params`` (in order; :func:`ros_value`).

    Parameters
    ----------
    params : mapping of str to value
        Node parameters.

    Returns
    -------
    list of str
        The arguments that follow ``--ros-args``.
    """
    out: List[str] = []
    for name, value in params.items():
        out += ['-p', '%s:=%s' % (name, ros_value(name, value))]
    return out


def _optional_number(value: Any, field: str) -> Optional[float]:
    from roofbolter_plant.errors import ParameterError
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError('%s: must be a number, got %r' % (field, value), field=field)
    return float(value)


@dataclasses.dataclass(frozen=True)
class RunConfig:
    """
    One run: a controller on a scenario's plant, with the overrides of the command line.

    Every field but ``controller`` and ``scenario`` defaults to the scenario's (None). The
    construction checks the fields' types and values that need no file; :meth:`resolve`
    checks them against the scenario.

    Parameters
    ----------
    controller : str
        A name of ``roofbolter_control.registry.CONTROLLERS``.
    scenario : str
        A packaged scenario name ('default', 'step', ...) or a scenario YAML path.
    preset : str, optional
        Controller gain preset, 'hydraulic' or 'paper'; None: the scenario's.
    gains : tuple of (str, value)
        Controller parameter overrides (``--set NAME=VALUE``), in the order given; a str
        value is typed by the YAML 1.2 rules (``'1e-3'`` is 0.001). A mapping is accepted
        and stored as such a tuple. Units: those of ``roofbolter_control.params``.
    seed : int, optional
        Measurement noise seed (>= 0); None: the scenario's.
    mode : str
        'lockstep' (simulated time stepped by the plant) or 'realtime' (the wall clock at
        the scenario's period).
    noise_std : float, optional
        Measurement noise std (rad/s, >= 0).
    duration : float, optional
        Run length (s, a whole number of the scenario's periods).
    input_delay : float, optional
        Input delay of the valve (s, >= 0: the plant applies at t the command given at
        t - S).
    valve_time_constant : float, optional
        Time constant of the spool's first-order lag (s, >= 0; 0 = the static valve).
    design_config : str, optional
        Hydraulic parameter file (SI units) the controller is designed from; None: the
        scenario's (design plant = true plant).
    plant_config : str, optional
        Hydraulic parameter file (SI units) the plant simulates; None: the scenario's.
    force : bool
        Run preset 'paper' on a hydraulic-model scenario anyway.

    Raises
    ------
    roofbolter_control.errors.UnknownControllerError
        ``controller`` is not registered (``unknown controller 'x'; valid: ...``).
    roofbolter_plant.errors.ParameterError
        A field of the wrong type or out of range, or a ``--set`` value that cannot be typed.
    """

    controller: str = 'smc_ineso'
    scenario: str = 'default'
    preset: Optional[str] = None
    gains: Tuple[Tuple[str, Any], ...] = ()
    seed: Optional[int] = None
    mode: str = 'lockstep'
    noise_std: Optional[float] = None
    duration: Optional[float] = None
    input_delay: Optional[float] = None
    valve_time_constant: Optional[float] = None
    design_config: Optional[str] = None
    plant_config: Optional[str] = None
    force: bool = False

    def __post_init__(self) -> None:
        from roofbolter_control.errors import UnknownControllerError
        from roofbolter_control.registry import CONTROLLERS
        from roofbolter_plant.errors import ParameterError
        if self.controller not in CONTROLLERS:
            raise UnknownControllerError('unknown controller %r; valid: %s'
                                         % (self.controller, ', '.join(CONTROLLERS)))
        if not isinstance(self.scenario, (str, os.PathLike)) or not os.fspath(self.scenario):
            raise ParameterError('scenario: must be a name or a path, got %r'
                                 % (self.scenario,), field='scenario')
        object.__setattr__(self, 'scenario', os.fspath(self.scenario))
        if self.preset is not None and self.preset not in ('hydraulic', 'paper'):
            raise ParameterError("preset: must be 'hydraulic' or 'paper', got %r"
                                 % (self.preset,), field='preset')
        if self.mode not in MODES:
            raise ParameterError('mode: must be one of %s, got %r' % (', '.join(MODES),
                                                                      self.mode), field='mode')
        if self.seed is not None and (isinstance(self.seed, bool)
                                      or not isinstance(self.seed, int)):
            raise ParameterError('seed: must be an integer, got %r' % (self.seed,),
                                 field='seed')
        for name in ('noise_std', 'duration', 'input_delay', 'valve_time_constant'):
            object.__setattr__(self, name, _optional_number(getattr(self, name), name))
        for name in ('design_config', 'plant_config'):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, os.fspath(value))
        gains = self.gains.items() if isinstance(self.gains, Mapping) else self.gains
        try:
            pairs = tuple((str(name), value) for name, value in gains)
        except (TypeError, ValueError):
            raise ParameterError('gains: must be (name, value) pairs, got %r' % (self.gains,),
                                 field='gains') from None
        object.__setattr__(self, 'gains', tuple(typed_params(dict(pairs)).items()))
        object.__setattr__(self, 'force', bool(self.force))

    @property
    def realtime(self) -> bool:
        """Whether the run steps on the wall clock (``mode`` 'realtime')."""
        return self.mode == 'realtime'

    def replace(self, **changes: Any) -> 'RunConfig':
        """
        Return a copy with ``changes`` (field name -> value), validated again.

        Parameters
        ----------
        **changes
            Fields of :class:`RunConfig`.

        Returns
        -------
        RunConfig
            The copy.
        """
        return dataclasses.replace(self, **changes)

    def resolve(self) -> 'ResolvedRun':
        """
        Check the run against its scenario; return the scenario, preset and gains it runs.

        Returns
        -------
        ResolvedRun
            The run with its scenario loaded and changed by the overrides.

        Raises
        ------
        roofbolter_plant.errors.ScenarioError
            The scenario (or ``plant_config``) cannot be loaded, or an override is invalid.
        roofbolter_plant.errors.ParameterError
            A ``gains`` ``h`` that is not the scenario's period, or a bad ``design_config``.
        PresetMismatchError
            The preset cannot drive the scenario's plant model (and not ``force``).
        OSError
            A file cannot be read.
        """
        from roofbolter_plant.errors import ParameterError
        from roofbolter_plant.scenario import Scenario
        scen = Scenario.load(self.scenario)          # validate before starting anything
        if self.plant_config:
            scen = scen.replace(hydraulics=os.path.abspath(self.plant_config))
        if self.noise_std is not None or self.duration is not None \
                or self.input_delay is not None or self.valve_time_constant is not None:
            scen = scen.replace(noise_std=self.noise_std, duration=self.duration,
                                input_delay=self.input_delay,
                                valve_time_constant=self.valve_time_constant)
        preset = resolve_preset(scen, self.preset, self.force)
        typed = dict(self.gains)
        if 'h' in typed and typed['h'] != scen.period:
            raise ParameterError('--set h=%r: the controller runs at the period of the '
                                 'scenario (%g s); change the period of the scenario instead'
                                 % (typed['h'], scen.period), field='h')
        design = None
        if self.design_config:
            from roofbolter_plant.hydraulics import load_params
            design = load_params(self.design_config)
        # the controller's step size is the scenario's: one source for h
        gains = dict(typed, h=float(scen.period))
        return ResolvedRun(config=self, scenario=scen, preset=preset, gains=gains,
                           design=design)


@dataclasses.dataclass(frozen=True)
class ResolvedRun:
    """
    A :class:`RunConfig` checked against its scenario (:meth:`RunConfig.resolve`).

    Attributes
    ----------
    config : RunConfig
        The run.
    scenario : Scenario
        The scenario with the run's overrides (plant file, noise, duration, delay, lag).
    preset : str
        The preset in force.
    gains : dict
        The controller's parameter overrides, typed, with ``h`` (s) the scenario's period.
    design : HydraulicParams or None
        The design plant read from ``config.design_config`` (None: the scenario's).
    """

    config: RunConfig
    scenario: 'Scenario'
    preset: str
    gains: Dict[str, Any]
    design: Any = None

    @property
    def design_file(self) -> str:
        """The hydraulic file the controller is designed from: ``design_config`` or the plant's."""
        return self.config.design_config or self.scenario.hydraulics

    def plant_parameters(self) -> Dict[str, Any]:
        """
        Return the plant node's start parameters that describe the run.

        Returns
        -------
        dict
            ``scenario`` (the file), ``mode`` and the overrides given (``seed``,
            ``noise_std`` rad/s, ``duration`` s, ``input_delay`` s, ``valve_time_constant``
            s), in that order. The launch settings (``autostart``, ``min_subscribers``, the
            real-time policy) are the launcher's.
        """
        c = self.config
        out: Dict[str, Any] = {'scenario': self.scenario.source or c.scenario, 'mode': c.mode}
        if c.seed is not None:
            out['seed'] = int(c.seed)
        for name in ('noise_std', 'duration', 'input_delay', 'valve_time_constant'):
            if getattr(c, name) is not None:
                out[name] = float(getattr(c, name))
        return out

    def controller_parameters(self) -> Dict[str, Any]:
        """
        Return the controller node's start parameters that describe the run.

        Returns
        -------
        dict
            ``algorithm``, ``preset``, ``plant_model``, ``mode``, ``force_preset`` (when
            forced), ``design_config`` (the absolute path of :attr:`design_file`, when there
            is one) and the gains with ``h`` (:attr:`gains`).
        """
        c = self.config
        out: Dict[str, Any] = {'algorithm': c.controller, 'preset': self.preset,
                               'plant_model': self.scenario.model, 'mode': c.mode}
        if c.force:
            out['force_preset'] = True
        if self.design_file:
            out['design_config'] = os.path.abspath(self.design_file)
        out.update(self.gains)
        return out
