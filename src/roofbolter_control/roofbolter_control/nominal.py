"""The nominal (design) plant a controller is designed from: :class:`NominalPlant`.

The hydraulic preset (:mod:`roofbolter_control.presets`) takes its scales from it: the time
scale from the hydraulic natural frequency w_h, the input scale from the nominal gain, the
projection range of f_hat, the dead-zone estimates, the current, spool and setpoint limits.
The control core defines it and never imports the plant package: the node or a runner passes
one in (:meth:`NominalPlant.from_mapping` takes a dict, a ``roofbolter_plant`` HydraulicParams
or any object with these attributes); :meth:`NominalPlant.default` reads the fields from the
design plant file, ``roofbolter_plant/config/hydraulics.yaml`` (a data dependency: the file is
found in the source tree or the installed share directory, no plant code runs).
"""

import dataclasses
import math
import os
from typing import Any, Dict, Mapping, Optional

from roofbolter_control._yaml import load_yaml
from roofbolter_control._yaml import package_file
from roofbolter_control.errors import NominalPlantError

_REQUIRED = ('f_nominal', 'f_min', 'f_max', 'i_max', 'delta_l', 'delta_r', 'speed_max')
_POSITIVE = ('f_nominal', 'f_min', 'f_max', 'i_max', 'speed_max', 'w_h', 'beta', 'D_m', 'V_r',
             'J_t', 'x_vmax', 'k_v')


@dataclasses.dataclass(frozen=True)
class NominalPlant:
    """
    What the controller designs assume about the plant (all SI).

    Attributes
    ----------
    f_nominal : float
        Nominal input gain f of Eq. 11 ((rad/s^3)/A), > 0.
    f_min, f_max : float
        Range of f ((rad/s^3)/A): the projection bounds of f_hat (Eq. 44, 55), > 0.
    i_max : float
        Upper end of the valve current range (A), > 0.
    delta_l, delta_r : float
        Dead-zone boundaries of Eq. 6 (A): the compensation's estimates (Eq. 7-9).
    speed_max : float
        Top of the speed range (rad/s), > 0: the setpoint clamp and the speed scale.
    i_min : float or None
        Lower end of the current range (A); None: ``-i_max``.
    w_h : float or None
        Hydraulic natural frequency (rad/s); None: :attr:`natural_frequency` computes it from
        ``beta``, ``D_m``, ``V_r``, ``J_t``.
    beta : float or None
        Effective bulk modulus (Pa).
    D_m : float or None
        Motor displacement (m^3/rad).
    V_r : float or None
        Oil volume of both motor chambers and lines (m^3).
    J_t : float or None
        Total inertia at the motor shaft (kg m^2).
    x_vmax : float or None
        Maximum spool displacement (m); with ``k_v`` it limits u to ``+-x_vmax / k_v``.
    k_v : float or None
        Spool gain (m/A).

    Raises
    ------
    NominalPlantError
        A value is not a finite number, a positive field is not > 0, or w_h can be neither
        taken nor computed.
    """

    f_nominal: float
    f_min: float
    f_max: float
    i_max: float
    delta_l: float
    delta_r: float
    speed_max: float
    i_min: Optional[float] = None
    w_h: Optional[float] = None
    beta: Optional[float] = None
    D_m: Optional[float] = None
    V_r: Optional[float] = None
    J_t: Optional[float] = None
    x_vmax: Optional[float] = None
    k_v: Optional[float] = None

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if v is None:
                if f.name in _REQUIRED:
                    raise NominalPlantError('nominal plant lacks %r' % f.name, field=f.name)
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise NominalPlantError('nominal plant %s: must be a finite number, got %r'
                                        % (f.name, v), field=f.name)
            if f.name in _POSITIVE and not v > 0.0:
                raise NominalPlantError('nominal plant %s: must be > 0, got %r' % (f.name, v),
                                        field=f.name)
            object.__setattr__(self, f.name, float(v))
        if self.w_h is None and None in (self.beta, self.D_m, self.V_r, self.J_t):
            raise NominalPlantError('nominal plant lacks w_h or beta, D_m, V_r, J_t (needed '
                                    'for w_h)', field='w_h')

    @property
    def natural_frequency(self) -> float:
        """Hydraulic natural frequency ``w_h = sqrt(4 beta D_m^2 / (V_r J_t))`` (rad/s).

        The one definition the control core uses; the ``w_h`` field, when given, wins.
        """
        if self.w_h is not None:
            return self.w_h
        beta, d_m, v_r, j_t = self.beta, self.D_m, self.V_r, self.J_t
        assert beta is not None and d_m is not None and v_r is not None and j_t is not None
        return math.sqrt(4.0 * beta * d_m ** 2 / (v_r * j_t))

    @property
    def current_min(self) -> float:
        """Lower end of the current range (A): ``i_min``, or ``-i_max`` when not given."""
        return self.i_min if self.i_min is not None else -self.i_max

    def as_dict(self) -> dict:
        """Return every field as a plain dict (None for those not given)."""
        return dataclasses.asdict(self)

    @classmethod
    def field_names(cls) -> tuple:
        """Return the names of the fields, required ones first."""
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_mapping(cls, data: Any, source: str = '') -> 'NominalPlant':
        """
        Build one from a mapping or an object with these fields (extra entries are ignored).

        Parameters
        ----------
        data : NominalPlant, mapping or object
            A :class:`NominalPlant` (returned as it is), a dict (e.g. a plant YAML file's), an
            object with ``as_dict()`` (e.g. ``roofbolter_plant`` HydraulicParams) or with the
            fields as attributes.
        source : str
            The file it came from, named in errors.

        Returns
        -------
        NominalPlant
            The nominal plant.

        Raises
        ------
        NominalPlantError
            A required field is missing or a value is bad; the message names the field (and
            the source).
        """
        if isinstance(data, cls):
            return data
        if hasattr(data, 'as_dict') and not isinstance(data, Mapping):
            data = data.as_dict()
        names = cls.field_names()
        if isinstance(data, Mapping):
            values = {k: data[k] for k in names if data.get(k) is not None}
        elif data is None or isinstance(data, (str, bytes, int, float, list, tuple)):
            raise NominalPlantError('nominal plant: must be a mapping, got %s'
                                    % type(data).__name__, source=source)
        else:
            values = {k: getattr(data, k) for k in names if getattr(data, k, None) is not None}
        kwargs: Dict[str, Any] = {k: values.get(k) for k in names}
        try:
            return cls(**kwargs)
        except NominalPlantError as err:
            if not source:
                raise
            raise NominalPlantError(str(err), field=err.field, source=source) from None

    @classmethod
    def load(cls, path: str) -> 'NominalPlant':
        """
        Read one from a YAML file (a plant parameter file: the fields are taken from it).

        Parameters
        ----------
        path : str
            The file.

        Returns
        -------
        NominalPlant
            The nominal plant.

        Raises
        ------
        NominalPlantError
            The file cannot be read or parsed, or lacks or has a bad field.
        """
        path = os.fspath(path)
        return cls.from_mapping(load_yaml(path, NominalPlantError), source=path)

    @classmethod
    def default(cls) -> 'NominalPlant':
        """
        Return the default nominal plant: the fields of :func:`default_path`'s file (cached).

        Returns
        -------
        NominalPlant
            The nominal plant.

        Raises
        ------
        NominalPlantError
            The file is missing or bad.
        """
        path = default_path()
        if path not in _cache:
            _cache[path] = cls.load(path)
        return _cache[path]


_cache: Dict[str, NominalPlant] = {}


PLANT_PACKAGE = 'roofbolter_plant'
"""The package that ships the design plant file: a data dependency (package.xml declares it)."""


def default_path() -> str:
    """
    Return the path of the design plant file, ``roofbolter_plant/config/hydraulics.yaml``.

    Found as :func:`roofbolter_ros.yamlio.package_path` finds a package's files (through
    :func:`roofbolter_control._yaml.package_file`): the source
    tree first, then the installed share directory (ament index); the source-tree path if
    neither exists (then loading it fails with a one-line :class:`NominalPlantError`).

    Returns
    -------
    str
        The path.
    """
    return package_file(PLANT_PACKAGE, 'config', 'hydraulics.yaml')
