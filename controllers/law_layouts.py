"""The laws' identifiers and the layouts of their vectors: what a controller class, a scenario and the pipeline
agree on, without the laws' code.

``LAWS`` maps a law's name to the identifier the pipeline dispatches on
(:func:`controllers.kernels.law_update`). Every vector of a law is laid out by a
:class:`~controllers.layout.Layout` defined here, once: the parameter vector (``*_PARAMS``), the state
(``*_STATE``) and the signals (``*_SIGNALS``, the controller's ``signal_names``). The classes pack their
vectors with these layouts; the kernels (:mod:`controllers.kernels`) index them with the constants unpacked
from the same layouts. This module imports neither numba nor the kernels, so that loading and validating a
scenario does not load the compiler.
"""

from __future__ import annotations

from .layout import Layout

# law identifiers of the pipeline (hydrosim.core.pipeline dispatches on them)
HOLD, PID, FULL_STATE, OBSERVER, SPO = 0, 1, 2, 3, 4
LAWS = {"hold": HOLD, "pid": PID, "full_state": FULL_STATE, "observer": OBSERVER, "spo": SPO}

EMPTY = Layout("empty", ())

PID_PARAMS = Layout("pid.params", ("kp", "ki", "kd", "tf", "u_max", "velocity_feedback", "dt"))
PID_STATE = Layout("pid.state", ("integral", "d", "e_prev", "has_prev"))
PID_SIGNALS = Layout("pid.signals", ("p_term", "i_term", "d_term", "saturated"))
P_KP, P_KI, P_KD, P_TF, P_UMAX, P_VFB, P_TS = PID_PARAMS.indices
X_INT, X_D, X_EPREV, X_HASPREV = PID_STATE.indices
G_PTERM, G_ITERM, G_DTERM, G_SAT = PID_SIGNALS.indices

FULL_STATE_PARAMS = Layout("full_state.params", ("J", "B", "kp", "kd", "c", "K_over_kd", "eps_c"))
FULL_STATE_SIGNALS = Layout("full_state.signals", ("s", "s_over_kd", "ctrl_in_layer", "a_sw"))
F_J, F_B, F_KP, F_KD, F_C, F_KSW, F_EPSC = FULL_STATE_PARAMS.indices
FG_S, FG_S_KD, FG_LAYER, FG_ASW = FULL_STATE_SIGNALS.indices

OBSERVER_PARAMS = Layout("observer.params", ("J", "B", "kp", "kd", "c", "K_over_kd", "eps_c", "k1", "k2", "alpha3",
                                             "eps0", "g_out", "g_in", "dt", "printed_eq11",
                                             "printed_eq24"))
SPO_STATE = Layout("spo.state", ("x1_hat", "x2_hat", "x3_hat"))
OBSERVER_SIGNALS = Layout("observer.signals", ("s", "s_hat", "s_over_kd", "s_hat_over_kd", "psi_hat", "D_hat",
                                               "x1_hat", "x2_hat", "x3_hat", "x1_err", "obs_in_layer",
                                               "ctrl_in_layer", "ubar", "a_sw"))
J_, B_, KP, KD, C, KSW, EPSC, K1, K2, A3, EPS0, GOUT, GIN, DT, PR11, PR24 = OBSERVER_PARAMS.indices
X1_HAT, X2_HAT, X3_HAT = SPO_STATE.indices
(OG_S, OG_S_HAT, OG_S_KD, OG_S_HAT_KD, OG_PSI, OG_D, OG_X1, OG_X2, OG_X3, OG_X1_ERR, OG_OBS_LAYER, OG_CTRL_LAYER,
 OG_UBAR, OG_ASW) = OBSERVER_SIGNALS.indices

SPO_PARAMS = Layout("spo.params", ("J", "B", "k1", "k2", "alpha3", "eps0", "dt", "printed_eq11"))
SPO_SIGNALS = Layout("spo.signals", ("psi_hat", "D_hat", "x1_hat", "x2_hat", "x3_hat", "x1_err", "obs_in_layer",
                                     "ubar"))
S_J, S_B, S_K1, S_K2, S_A3, S_EPS0, S_TS, S_PR11 = SPO_PARAMS.indices
SG_PSI, SG_D, SG_X1, SG_X2, SG_X3, SG_X1_ERR, SG_OBS_LAYER, SG_UBAR = SPO_SIGNALS.indices
