# Copyright 2025 Roofbolter control maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
The paper's eight performance indices (Section 4, Tables 2-5): the project's one definition.

Pure (numpy only, no rclpy): the bag scorer (:mod:`roofbolter_analysis.scoring`), the reports
(:mod:`roofbolter_analysis.compare`), the in-process runs and the measurements behind
DEVIATIONS.md (``roofbolter_study.batch``, ``noise_sweep``, ``deviations``) and the Monte Carlo
study (``roofbolter_study.scalar_loop`` and its compiled engine) all score with
:func:`compute_indices`, over the samples of steps 0..N a lockstep bag holds.
"""

from typing import Dict
from typing import Optional
from typing import Tuple

import numpy as np
from numpy.typing import ArrayLike

ERROR_INDICES = ('MAAE', 'MEAE', 'SDAE', 'ITAE')
"""Indices of the tracking error e (rad/s, rad/s, rad/s, rad*s)."""
INPUT_INDICES = ('MAACI', 'MEACI', 'SDACI', 'ITACI')
"""Indices of the control input u (A, A, A, A*s^2)."""
INDICES = ERROR_INDICES + INPUT_INDICES
"""The eight, in the paper's order."""


def _four(t: np.ndarray, x: np.ndarray, t0: float) -> Tuple[float, float, float, float]:
    """max, mean, population std of |x| and integral of (t - t0)|x| dt (trapezoid rule)."""
    a = np.abs(x)
    if a.size == 1:
        integral = 0.0
    else:
        f = (t - t0) * a
        integral = float(np.sum(np.diff(t) * (f[1:] + f[:-1])) * 0.5)
    return float(np.max(a)), float(np.mean(a)), float(np.std(a, ddof=0)), integral


def compute_indices(t: ArrayLike, e: ArrayLike, u: ArrayLike,
                    t0: Optional[float] = None) -> Dict[str, float]:
    """
    Return the paper's eight indices of the tracking error e and the control input u.

    With samples k = 0..N-1 at times t_k (s), a_k = |e_k| and b_k = |u_k|:

    * MAAE  = max_k a_k                                  (rad/s)
    * MEAE  = (1/N) sum_k a_k                            (rad/s)
    * SDAE  = sqrt((1/N) sum_k (a_k - MEAE)^2)           (rad/s), population std, ddof = 0
    * ITAE  = integral of (t - t0) |e| dt over [t_0, t_{N-1}], trapezoid rule:
              sum_{k=0}^{N-2} (t_{k+1} - t_k) * (g_k + g_{k+1}) / 2,  g_k = (t_k - t0) a_k
              (rad*s); 0 for a single sample
    * MAACI, MEACI, SDACI, ITACI: the same four of u (A, A, A, A*s^2).

    Parameters
    ----------
    t : array_like
        Sample times (s), non-decreasing.
    e : array_like
        Tracking error samples (rad/s), e = x_d1 - x2.
    u : array_like
        Control input samples (A).
    t0 : float, optional
        Time origin of the ITAE weight (s); default t[0], the first sample.

    Returns
    -------
    dict
        Keys MAAE, MEAE, SDAE, ITAE, MAACI, MEACI, SDACI, ITACI (floats).  NaN samples make
        the affected indices NaN.

    Raises
    ------
    ValueError
        Empty or mismatched arrays, or decreasing times.
    """
    t = np.asarray(t, dtype=float).ravel()
    e = np.asarray(e, dtype=float).ravel()
    u = np.asarray(u, dtype=float).ravel()
    if t.size == 0:
        raise ValueError('no samples to score')
    if not t.size == e.size == u.size:
        raise ValueError(f't, e and u differ in length ({t.size}, {e.size}, {u.size})')
    if t.size > 1 and np.any(np.diff(t) < 0):
        raise ValueError('sample times decrease')
    origin = float(t[0]) if t0 is None else float(t0)
    result = dict(zip(ERROR_INDICES, _four(t, e, origin)))
    result.update(zip(INPUT_INDICES, _four(t, u, origin)))
    return result


def step_indices(h: float, e: ArrayLike, u: ArrayLike) -> Dict[str, float]:
    """
    Return :func:`compute_indices` of per-step samples k = 0..len(e) - 1 at t_k = k h.

    Parameters
    ----------
    h : float
        Control period (s).
    e : array_like
        Tracking error of each step (rad/s), steps 0..N for a whole lockstep run.
    u : array_like
        Control input of each step (A).

    Returns
    -------
    dict
        The eight indices (see :func:`compute_indices`).

    Raises
    ------
    ValueError
        Empty or mismatched arrays.
    """
    return compute_indices(np.arange(np.size(e)) * h, e, u)
