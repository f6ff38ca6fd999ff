"""The paper's sliding-mode laws: SMC, PDSMC (full state) and SMCSPO, PDSMCSPO (position only, with SPO).

Conventions (docs/paper.md): error e = x - x_d (Eq. 17), so a step of +1 starts with e = -1; plant
J*th'' + B*th' = u + D (Eq. 3); J, B are the *nominal* values the law assumes (gains ``J``, ``B``);
sat(z) clips to [-1, 1] and eps_c = 0 means sign() (sign(0) = 0). Torques in N m.

The PD surface is a rescaled SMC surface: s_PD = kd*e' + kp*e = kd*(e' + (kp/kd)*e), and every PD law
divides by kd, so PDSMC(K', kp, kd, eps_c) is exactly SMC(K'/kd, kp/kd, eps_c/kd) and PDSMCSPO likewise
SMCSPO (``Gains.matched()``). Both PD and SMC laws are implemented by one core with (kp, kd), the SMC laws
being kd = 1, kp = c, K' = K.

Signals (floats, after each update; the values at the sample, i.e. those used for that torque):
``s`` is the paper's raw sliding surface s = kd*e' + kp*e on the TRUE state (Eq. 28; Eq. 17 form
e' + c*e for the SMC laws), **not** divided by kd; ``s_over_kd`` = s/kd is the SMC-equivalent surface
that comparisons across the laws should use. For the observer laws ``s`` uses the y_dot the testbed
passes (the true velocity) and is only logged, never used for the torque; ``s_hat`` (Eq. 36, raw) and
``s_hat_over_kd`` are the estimated surface the law uses. ``ctrl_in_layer`` = 1.0 if |s_hat| <= eps_c
(|s| for the full-state laws); ``a_sw`` = -(K'/kd)*sat(s/eps_c) (rad/s^2), the switching part of the
commanded acceleration (+-K'/kd outside the layer and always with eps_c = 0). Observer laws also log
psi_hat (rad/s^2), D_hat = J*psi_hat (N m), x1_hat, x2_hat, x3_hat, x1_err = x1_hat - y,
obs_in_layer (1.0 if |x1_err| <= eps0) and ubar (Eq. 6, alpha3*ubar in rad/s^2).
"""

from __future__ import annotations

from . import law_layouts
from .base import KernelController
from .design import PDSMCGains, PDSMCSPOGains, SMCGains, SMCSPOGains
from .spo import SPO


class _FullStateSliding(KernelController):
    """u = J*(-(K'/kd)*sat(s/eps_c) + xd'' - (kp/kd)*e') + B*x', s = kd*e' + kp*e (needs x');
    :func:`controllers.kernels.full_state_law`."""

    needs_velocity = True
    signal_names = law_layouts.FULL_STATE_SIGNALS.names
    kernel = "full_state"
    params_layout = law_layouts.FULL_STATE_PARAMS

    def __init__(self, gains, dt: float):
        super().__init__()
        self.gains = gains
        self.dt = float(dt)
        kp, kd = self._surface(gains)
        self.params = self.params_layout.pack(J=gains.J, B=gains.B, kp=kp, kd=kd, c=kp / kd, K_over_kd=gains.K / kd,
                                              eps_c=gains.eps_c)

    @staticmethod
    def _surface(gains) -> tuple[float, float]:  # pragma: no cover - overridden
        raise NotImplementedError

    def reset(self, t0: float, y0: float, y_dot0: float = 0.0) -> None:
        self.signal_values[:] = 0.0

    def update(self, t, y, xd, xd_dot, xd_ddot, y_dot=0.0):
        return _kernels().full_state_law(self.params, self.signal_values, y, xd, xd_dot, xd_ddot, y_dot)

    def warnings(self) -> list[str]:
        return self.gains.warnings()


class SMC(_FullStateSliding):
    """Conventional SMC with full state feedback (the kd = 1, kp = c case of Eq. 35 corrected).

    s = e' + c*e (Eq. 17 on the true state); s' = -K*sat(s/eps_c) (Eq. 21, with the Eq. 22 layer written
    s/eps_c) gives u = J*(-K*sat(s/eps_c) + xd'' - c*e') + B*x'. The paper prints no separate SMC law; this
    is Table 2's SMC column. Departures: as for :class:`PDSMC` (sign of psi, B*x' term, s/eps_c in the layer).
    """

    name = "smc"
    Gains = SMCGains

    @staticmethod
    def _surface(gains):
        return gains.c, 1.0


class PDSMC(_FullStateSliding):
    """PD sliding mode control with full state feedback (Eqs. 28-35 corrected).

    s = kd*e' + kp*e (Eq. 28); s' = kd*{(u - B*x' + psi)/J - xd''} + kp*e' (Eq. 33 with +psi, as Eq. 29);
    imposing s' = -K'*sat(s/eps_c) gives Eq. 35 with K' in place of the printed K:
    u = J*(-(K'/kd)*sat(s/eps_c) + xd'' - (kp/kd)*e') + B*x'.
    Departures from the printed text: Eqs. 33-35 print K and -psi; the consistent form (Eq. 29) has K'
    and +psi. Eq. 22's layer eps_c/s is s/eps_c. Exactly SMC(K'/kd, kp/kd, eps_c/kd).
    """

    name = "pdsmc"
    Gains = PDSMCGains

    @staticmethod
    def _surface(gains):
        return gains.kp, gains.kd


class _ObserverSliding(KernelController):
    """One control step of docs/paper.md ("One control step"), position measurement only;
    :func:`controllers.kernels.observer_law` (steps 1-5)."""

    needs_velocity = False
    signal_names = law_layouts.OBSERVER_SIGNALS.names
    kernel = "observer"
    params_layout = law_layouts.OBSERVER_PARAMS
    state_layout = law_layouts.SPO_STATE

    def __init__(self, gains, dt: float):
        super().__init__()
        self.gains = gains
        self.dt = float(dt)
        self.observer = SPO(gains.observer(), dt)
        self.state = self.observer.state  # one state: the observer's
        kp, kd = self._surface(gains)
        c = kp / kd
        # (k2 + (kp/kd)*k1) and k1^2/eps0, the coefficients of sigma (Eqs. 24/40 corrected)
        g_out = gains.k2 + c * gains.k1
        g_in = g_out - (gains.k1 * gains.k1 / gains.eps0 if gains.eps0 > 0 else 0.0)
        printed = gains.printed
        if "eq24" in printed:  # Eqs. 40/61-64 as printed: x1_err*{k2/eps0 + c*k1/eps0 - k1^2/eps0}
            if not gains.eps0 > 0:
                raise ValueError("printed eq24 needs eps0 > 0 (it divides x1_err by eps0)")
            g_in = g_out - gains.k1 * gains.k1
        self.params = self.params_layout.pack(J=gains.J, B=gains.B, kp=kp, kd=kd, c=c, K_over_kd=gains.K / kd,
                                              eps_c=gains.eps_c, k1=gains.k1, k2=gains.k2, alpha3=gains.alpha3,
                                              eps0=gains.eps0, g_out=g_out, g_in=g_in, dt=self.dt,
                                              printed_eq11=1.0 if "eq11" in printed else 0.0,
                                              printed_eq24=1.0 if "eq24" in printed else 0.0)
        self.reset(0.0, 0.0)

    @staticmethod
    def _surface(gains) -> tuple[float, float]:  # pragma: no cover - overridden
        raise NotImplementedError

    def reset(self, t0: float, y0: float, y_dot0: float = 0.0) -> None:
        """Observer at x1_hat = y0, x2_hat = y_dot0 (the known initial velocity), psi_hat = 0."""
        self.observer.reset(y0, y_dot0)
        self.signal_values[:] = 0.0

    def update(self, t, y, xd, xd_dot, xd_ddot, y_dot=0.0):
        return _kernels().observer_law(self.params, self.state, self.signal_values, y, xd, xd_dot, xd_ddot, y_dot)

    def warnings(self) -> list[str]:
        return self.gains.warnings()


class SMCSPO(_ObserverSliding):
    """SMC with sliding perturbation observer (Eqs. 17-27, 60-62 corrected), position measurement only.

    s_hat = (x1_hat' - xd') + c*(x1_hat - xd) with x1_hat' = x2_hat - k1*sat(x1_err/eps0) (Eqs. 17, 19);
    alpha3*ubar = -K*sat(s_hat/eps_c) + (k2 + c*k1 - [|x1_err| <= eps0]*k1^2/eps0)*sat(x1_err/eps0)
    - c*(x2_hat - xd') - psi_hat + xd'' (Eq. 24; Eqs. 61-62 are its two branches); u = J*alpha3*ubar
    + B*x2_hat (Eq. 60). Then the SPO update (see :mod:`controllers.spo`).

    Departures from the printed text and why (docs/paper.md); each of Eq. 11, Eq. 24, Eq. 47 can be switched
    back to its printed form with the ``printed`` gain (``controllers.design.PRINTED``):
    Eqs. 23-24, 61-62: the k1 term is k1^2/eps0^2 times x1_err (printed k1^2/eps0), i.e. k1^2/eps0 times
    sigma, and only inside the observer layer (outside, sigma is constant and its derivative vanishes);
    Eq. 19: s_err uses d/dt(x1_err), so s_hat is built from x1_hat' = x2_hat - k1*sigma;
    Eq. 22: s/eps_c inside the layer (printed eps_c/s); Eq. 60: B*x2_hat (printed D*x2_hat);
    Eq. 61: c*(x2_hat - xd') (printed x2). The reaching condition Eq. 26 (K > k1^2/eps0) is reported
    by :meth:`warnings`, never enforced; Table 4 breaks it.
    """

    name = "smcspo"
    Gains = SMCSPOGains

    @staticmethod
    def _surface(gains):
        return gains.c, 1.0


class PDSMCSPO(_ObserverSliding):
    """PD sliding mode control with sliding perturbation observer (Eqs. 36-43, 60, 63-64 corrected).

    s_hat = kd*(x1_hat' - xd') + kp*(x1_hat - xd) (Eq. 36, raw, not divided by kd);
    alpha3*ubar = -(K'/kd)*sat(s_hat/eps_c) + (k2 + (kp/kd)*k1 - [|x1_err| <= eps0]*k1^2/eps0)*sigma
    - (kp/kd)*(x2_hat - xd') - psi_hat + xd'' (Eq. 40; Eqs. 63-64 are its two branches);
    u = J*alpha3*ubar + B*x2_hat (Eq. 60). Then the SPO update.

    Departures: as for :class:`SMCSPO` (k1^2/eps0^2 in Eqs. 39-40, 63-64; s/eps_c; B*x2_hat), with K' the
    switching gain (gain ``K``). Exactly SMCSPO(K'/kd, kp/kd, eps_c/kd) with the same observer
    (``PDSMCSPOGains.matched()``). The reaching condition Eq. 42 (K' > kd*k1^2/eps0) is reported by
    :meth:`warnings`; Table 4 breaks it.
    """

    name = "pdsmcspo"
    Gains = PDSMCSPOGains

    @staticmethod
    def _surface(gains):
        return gains.kp, gains.kd


__all__ = ["PDSMC", "PDSMCSPO", "SMC", "SMCSPO"]


def _kernels():
    """The laws' compiled kernels, imported on first use (loading a scenario does not need the compiler)."""
    from . import kernels

    return kernels
