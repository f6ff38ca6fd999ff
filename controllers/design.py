"""Gains of the paper's sliding-mode laws, as data, and the design rules that produce them.

Every law takes a frozen dataclass of gains named by the paper's symbols (units: lam in 1/s; eps0 in rad;
eps_c in the unit of the law's sliding surface, rad/s for kd = 1; K (K' for the PD laws) in rad/s^2; c in
1/s; kp in 1/s, kd dimensionless, so s = kd*e' + kp*e is in rad/s; k1 in rad/s; k2 in rad/s^2; alpha3 in
1/sqrt(s) so that alpha3^2*(k2/eps0) = lam^3; J in kg m^2 and B in N m s/rad, the *nominal* plant the law
assumes, independent of the simulated plant; psi_max in rad/s^2, an optional stated bound on |psi| used
only to check Eq. 30).

Design rules (named constructors, all functions of ``lam``):

- Eq. 47 corrected ("paper" observer design, see docs/paper.md): k1 = 3*lam*eps0,
  k2 = 3*lam^2*eps0 (the paper prints k2/eps0 = lam; Table 4's 2700 = 3*30^2), alpha3 = sqrt(lam/3),
  K = lam*eps_c, c = kp/kd = lam. It puts the observer poles (Eq. 45) at -lam *on a plant with B = 0*;
  on the J, B plant (b = B/J) the polynomial driven by D/J becomes p^3 + (a1 + b) p^2 + (a1*b + a2) p
  + alpha3^2*a2 with a1 = k1/eps0, a2 = k2/eps0, and the observer loses bandwidth.
- "plant-aware" observer design (docs/paper.md): k1/eps0 = 3*lam - b, k2/eps0 = 3*lam^2 - (k1/eps0)*b,
  alpha3^2 = lam^3/(k2/eps0); the poles of psi_hat/(D/J) are back at -lam. Valid for lam > b/3.
- For the PD laws the rule is applied as Table 4 prints it: K' = lam*eps_c (K'/eps_c = 30) and
  kp = kd*lam. These gains are **not matched** to the SMC column: PD(K', kp, kd, eps_c) is exactly
  SMC(K'/kd, kp/kd, eps_c/kd) (:meth:`PDSMCGains.matched`), so Table 4's PDSMCSPO equals SMCSPO with
  K = 60, eps_c = 2, not Table 4's K = 30, eps_c = 1. (Inside the boundary layer both have the same
  K/eps_c = lam; they differ in the reaching phase only.)

``Gains.from_mapping(values)`` builds gains from a scenario's table: give ``lam`` and let the rest
follow, or give every gain; explicitly given gains override the derived ones and are kept exactly.
Nothing is ever changed silently: conditions of the paper that a gain set breaks (Eq. 26 / Eq. 42
reaching, Eq. 30 switching gain vs perturbation bound, k2 > |psi| of Sec. 2.2.1, 0 < kd < 1 of Sec. 2.3)
are reported by ``warnings()``.

``printed`` (observer laws and the SPO): a list of printed forms to switch on instead of the corrections
(:data:`PRINTED`: "eq11", "eq24", "eq47"), for showing what each correction is for; default none.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any, ClassVar, NamedTuple

from .base import GainError, check_finite
from .keys import check_known

J_TABLE1 = 303.0
"""Moment of inertia of the hydraulic link, kg m^2 (Table 1)."""
B_TABLE1 = 15355.0
"""Damping of the hydraulic link, N m s/rad (Table 1)."""
DESIGNS = ("paper", "plant-aware")
"""Observer design rules: "paper" (Eq. 47 corrected) and "plant-aware" (poles at -lam on the J, B plant)."""


# --------------------------------------------------------------------------------------------------
# Design rules as functions
# --------------------------------------------------------------------------------------------------
class ObserverGains(NamedTuple):
    """The sliding perturbation observer's gains: k1 (rad/s), k2 (rad/s^2), alpha3."""

    k1: float
    k2: float
    alpha3: float


def _check_lam(lam: Any) -> float:
    lam = check_finite("lam", lam)
    if lam <= 0:
        raise GainError("lam", f"expected > 0 (1/s), got {lam}")
    return lam


def paper_observer_gains(lam: float, eps0: float = 1.0, printed: bool = False) -> ObserverGains:
    """Eq. 47 corrected: k1 = 3*lam*eps0, k2 = 3*lam^2*eps0, alpha3 = sqrt(lam/3).

    Puts the roots of Eq. 45's cubic p^3 + (k1/eps0) p^2 + (k2/eps0) p + alpha3^2 (k2/eps0) at -lam.
    ``printed``: Eq. 47 as printed, k2 = lam*eps0 (docs/paper.md, "Eq. 47"); the cubic is then
    p^3 + 3*lam p^2 + lam p + lam^2/3, not (p + lam)^3.
    """
    lam = _check_lam(lam)
    eps0 = check_finite("eps0", eps0)
    if eps0 <= 0:
        raise GainError("eps0", f"expected > 0 to derive k1 = 3*lam*eps0 from lam, got {eps0}")
    k2 = lam * eps0 if printed else 3.0 * lam * lam * eps0
    return ObserverGains(3.0 * lam * eps0, k2, math.sqrt(lam / 3.0))


def plant_aware_observer_gains(lam: float, eps0: float = 1.0, J: float = J_TABLE1,
                               B: float = B_TABLE1) -> ObserverGains:
    """Observer gains that put the poles of psi_hat/(D/J) at -lam on the nominal plant J, B.

    With b = B/J: k1/eps0 = 3*lam - b, k2/eps0 = 3*lam^2 - (k1/eps0)*b, alpha3^2 = lam^3/(k2/eps0), so
    p^3 + (k1/eps0 + b) p^2 + ((k1/eps0)*b + k2/eps0) p + alpha3^2*(k2/eps0) = (p + lam)^3.
    Valid for lam > b/3 (k1 > 0); raises :class:`GainError` naming ``lam`` otherwise. B = 0 gives Eq. 47.
    """
    lam = _check_lam(lam)
    eps0 = check_finite("eps0", eps0)
    J = check_finite("J", J)
    B = check_finite("B", B)
    if eps0 <= 0:
        raise GainError("eps0", f"expected > 0 to derive k1 = (3*lam - B/J)*eps0 from lam, got {eps0}")
    if J <= 0:
        raise GainError("J", f"expected > 0 (kg m^2), got {J}")
    if B < 0:
        raise GainError("B", f"expected >= 0 (N m s/rad), got {B}")
    b = B / J
    if not lam > b / 3.0:
        raise GainError("lam", f"the plant-aware observer design needs lam > B/(3*J) = {b / 3.0:.6g} 1/s "
                               f"(J = {J:g}, B = {B:g}), got {lam:g}")
    a1 = 3.0 * lam - b
    a2 = 3.0 * lam * lam - a1 * b
    return ObserverGains(a1 * eps0, a2 * eps0, math.sqrt(lam ** 3 / a2))


def switching_gain(lam: float, eps_c: float) -> float:
    """K = lam*eps_c (Eq. 47: K/eps_c = lam). Needs eps_c > 0: with eps_c = 0 give K explicitly."""
    lam = _check_lam(lam)
    eps_c = check_finite("eps_c", eps_c)
    if eps_c <= 0:
        raise GainError("K", f"cannot be derived as lam*eps_c with eps_c = {eps_c:g}: give K explicitly")
    return lam * eps_c


def observer_gains(lam: float, eps0: float = 1.0, design: str = "paper", J: float = J_TABLE1,
                   B: float = B_TABLE1, printed_eq47: bool = False) -> ObserverGains:
    """The observer gains of the named design rule ("paper" or "plant-aware"); ``printed_eq47``: the
    paper design with Eq. 47's k2 as printed (only with design "paper")."""
    _check_design(design)
    if design == "paper":
        return paper_observer_gains(lam, eps0, printed_eq47)
    if printed_eq47:
        raise GainError("printed", "eq47 (k2/eps0 = lam as printed) applies to the 'paper' design only")
    return plant_aware_observer_gains(lam, eps0, J, B)


def observer_polynomial(k1: float, k2: float, alpha3: float, eps0: float, b: float = 0.0) -> tuple:
    """Coefficients (highest power first) of the observer's error characteristic polynomial.

    Inside the observer layer, on the plant J*th'' + B*th' = u + D driven with u = J*a + B*x2_hat
    (Eq. 60) and b = B/J, the errors obey x1e' = -a1*x1e + x2e, x2e' = -a2*x1e - b*x2e + psi_hat - D/J,
    psi_hat' = -alpha3^2*a2*x1e (a1 = k1/eps0, a2 = k2/eps0), hence
    p^3 + (a1 + b) p^2 + (a1*b + a2) p + alpha3^2*a2. With b = 0 this is Eq. 45's cubic.
    """
    a1, a2 = k1 / eps0, k2 / eps0
    return (1.0, a1 + b, a1 * b + a2, alpha3 * alpha3 * a2)


def psi_hat_over_disturbance(p: complex, k1: float, k2: float, alpha3: float, eps0: float,
                             b: float = 0.0) -> complex:
    """psi_hat/(D/J) at Laplace variable p (use p = 1j*w), for the plant with b = B/J."""
    c = observer_polynomial(k1, k2, alpha3, eps0, b)
    return c[3] / (((p + c[1]) * p + c[2]) * p + c[3])


def psi_hat_over_psi(p: complex, k1: float, k2: float, alpha3: float, eps0: float) -> complex:
    """psi_hat/psi at p, psi the whole perturbation of Eq. 8 (psi = D/J + (B/J)*(x2_hat - x2)).

    Independent of b: the observer sees psi, whatever it is made of. Eq. 48 for the Eq. 47 gains.
    """
    return psi_hat_over_disturbance(p, k1, k2, alpha3, eps0, 0.0)


# --------------------------------------------------------------------------------------------------
# Gains dataclasses
# --------------------------------------------------------------------------------------------------
def _check_design(design: Any) -> str:
    if not isinstance(design, str) or design not in DESIGNS:
        raise GainError("design", f"expected one of {', '.join(repr(d) for d in DESIGNS)}, got {design!r}")
    return design


_RULES = {
    # name: (predicate, text)
    "lam": (lambda v: v > 0, "> 0 (1/s)"),
    "eps0": (lambda v: v >= 0, ">= 0 (rad)"),
    "eps_c": (lambda v: v >= 0, ">= 0"),
    "K": (lambda v: v >= 0, ">= 0 (rad/s^2)"),
    "c": (lambda v: v > 0, "> 0 (1/s)"),
    "kp": (lambda v: v > 0, "> 0 (1/s)"),
    "kd": (lambda v: v > 0, "> 0"),
    "k1": (lambda v: v > 0, "> 0 (rad/s)"),
    "k2": (lambda v: v > 0, "> 0 (rad/s^2)"),
    "alpha3": (lambda v: v > 0, "> 0"),
    "J": (lambda v: v > 0, "> 0 (kg m^2)"),
    "B": (lambda v: v >= 0, ">= 0 (N m s/rad)"),
    "psi_max": (lambda v: v >= 0, ">= 0 (rad/s^2)"),
}
_OPTIONAL = ("lam", "psi_max")


PRINTED = ("eq11", "eq24", "eq47")
"""The printed forms a law can be switched to (``printed`` gain; docs/paper.md): ``eq11`` the observer's
x2_hat' without + psi_hat; ``eq24`` the sigma term as Eqs. 40/61-64 print it, x1_err*{k2/eps0 + c*k1/eps0
- k1^2/eps0} linear at every x1_err; ``eq47`` k2/eps0 = lam in the "paper" observer design. Default: none
(the corrected laws)."""


def _check_printed(value: Any) -> tuple[str, ...]:
    items = (value,) if isinstance(value, str) else tuple(value)
    for item in items:
        if item not in PRINTED:
            near = difflib.get_close_matches(str(item), PRINTED, n=1)
            hint = f" (did you mean '{near[0]}'?)" if near else ""
            raise GainError("printed", f"unknown printed form {item!r}{hint}; valid: {', '.join(PRINTED)}")
    return tuple(sorted(set(items)))


def _check_value(name: str, value: Any) -> Any:
    """The validated value of gain ``name`` (float, or the design's name, or None where optional)."""
    if name == "design":
        return _check_design(value)
    if name == "printed":
        return _check_printed(value)
    if value is None and name in _OPTIONAL:
        return None
    value = check_finite(name, value)
    ok, text = _RULES[name]
    if not ok(value):
        raise GainError(name, f"expected {text}, got {value}")
    return value


def _derive_observer(lam: float, d: Mapping[str, Any], given: Mapping[str, Any]) -> dict[str, float]:
    """k1, k2, alpha3 from lam by d["design"], unless all three are given (then nothing to derive)."""
    if all(name in given for name in ObserverGains._fields):
        return {}
    printed = _check_printed(d.get("printed", ()))
    return observer_gains(lam, d["eps0"], d["design"], d["J"], d["B"], printed_eq47="eq47" in printed)._asdict()


class _Gains:
    """Shared machinery of the gains dataclasses: validation, from_mapping, warnings."""

    _derived: ClassVar[tuple[str, ...]] = ()
    """Gains that ``lam`` determines (required when ``lam`` is not given)."""

    def __post_init__(self):
        for f in fields(self):  # type: ignore[arg-type]
            object.__setattr__(self, f.name, _check_value(f.name, getattr(self, f.name)))

    # -- building ---------------------------------------------------------------------------------
    @classmethod
    def _derive(cls, lam: float, given: Mapping[str, Any]) -> dict[str, float]:  # pragma: no cover
        raise NotImplementedError

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]):
        """Build from a scenario's gains table.

        Unknown keys raise :class:`GainError` (with a did-you-mean). If ``lam`` is given, the gains it
        determines (``cls._derived``) follow from the class's design rule; explicitly given gains override
        the derived ones and are kept exactly. Without ``lam`` each of ``cls._derived`` must be given.
        """
        check_known(values, [f.name for f in fields(cls)], GainError, "gain")  # type: ignore[arg-type]
        for key, value in values.items():  # check what was given before deriving from it
            _check_value(key, value)
        kwargs: dict[str, Any] = {}
        if values.get("lam") is not None:
            lam = _check_lam(values["lam"])
            if any(name not in values for name in cls._derived):
                kwargs.update(cls._derive(lam, values))
        else:
            for name in cls._derived:
                if name not in values:
                    raise GainError(name, "missing: give it, or give lam to derive it from the design rule")
        kwargs.update(values)
        return cls(**kwargs)

    @classmethod
    def _defaults(cls, given: Mapping[str, Any]) -> dict[str, Any]:
        """The given value or the dataclass default of every field (for a design rule's inputs)."""
        out = {}
        for f in fields(cls):  # type: ignore[arg-type]
            out[f.name] = given[f.name] if f.name in given else f.default
        return out

    # -- conditions -------------------------------------------------------------------------------
    def _switching(self) -> tuple[float, float, str]:
        """(switching gain, kd, symbol)."""
        return self.K, getattr(self, "kd", 1.0), ("K'" if hasattr(self, "kd") else "K")  # type: ignore

    def _eq30(self) -> list[str]:
        psi_max = getattr(self, "psi_max", None)
        if psi_max is None:
            return []
        K, kd, sym = self._switching()
        if hasattr(self, "kd"):
            if not K > kd * psi_max:
                return [f"Eq. 30 violated: {sym} = {K:g} rad/s^2 <= kd*psi_max = {kd:g}*{psi_max:g} = "
                        f"{kd * psi_max:g} rad/s^2 (switching gain below the stated perturbation bound)"]
        elif not K > psi_max:
            return [f"Eq. 30 (kd = 1; Eq. 54 eta > 0) violated: K = {K:g} rad/s^2 <= psi_max = {psi_max:g} "
                    f"rad/s^2 (switching gain below the stated perturbation bound)"]
        return []

    def _kd_range(self) -> list[str]:
        kd = getattr(self, "kd", None)
        if kd is not None and not kd < 1.0:
            return [f"Sec. 2.3 (Eq. 28) expects 0 < kd < 1, got kd = {kd:g}"]
        return []

    def _k2_bound(self) -> list[str]:
        psi_max = getattr(self, "psi_max", None)
        k2 = getattr(self, "k2", None)
        if psi_max is not None and k2 is not None and not k2 > psi_max:
            return [f"Sec. 2.2.1 (after Eq. 13) expects k2 > |psi|: k2 = {k2:g} rad/s^2 <= psi_max = "
                    f"{psi_max:g} rad/s^2"]
        return []

    def _reaching(self) -> list[str]:
        if not hasattr(self, "k1") or not hasattr(self, "K"):
            return []
        K, kd, sym = self._switching()
        k1, eps0 = self.k1, self.eps0  # type: ignore[attr-defined]
        pd = hasattr(self, "kd")
        eq = "Eq. 42" if pd else "Eq. 26"
        rhs_text = "kd*k1^2/eps0" if pd else "k1^2/eps0"
        if eps0 == 0:
            return [f"{eq} reaching condition {sym} > {rhs_text} cannot hold with eps0 = 0"]
        bound = kd * k1 * k1 / eps0
        if not K > bound:
            nums = f"{kd:g}*{k1:g}^2/{eps0:g}" if pd else f"{k1:g}^2/{eps0:g}"
            return [f"{eq} reaching condition violated: {sym} = {K:g} rad/s^2 <= {rhs_text} = {nums} = "
                    f"{bound:g} rad/s^2 (s_hat*s_hat' <= 0 is not guaranteed while x2_hat is in error; a sufficient "
                    f"condition, which the paper's Table 4 gains break too: meet it with gains.K > {bound:g})"]
        return []

    def warnings(self) -> list[str]:
        """Conditions of the paper that these gains break (empty when none).

        Checked: the reaching condition Eq. 26 (K > k1^2/eps0, SMCSPO) or Eq. 42 (K' > kd*k1^2/eps0,
        PDSMCSPO); Eq. 30 (K' > kd*|psi|, and K > |psi| for kd = 1) and k2 > |psi| (Sec. 2.2.1) only
        when ``psi_max`` is given (no stated bound: not checked); 0 < kd < 1 (Sec. 2.3) for the PD laws.
        """
        return self._reaching() + self._eq30() + self._k2_bound() + self._kd_range()


@dataclass(frozen=True)
class SPOGains(_Gains):
    """Gains of the sliding perturbation observer (Eqs. 11-13 corrected).

    k1 (rad/s), k2 (rad/s^2), alpha3: observer gains; eps0 (rad): observer boundary layer (0: sign());
    J, B: nominal plant used to turn a torque into ubar (Eq. 60) and psi_hat into D_hat = J*psi_hat;
    lam: the design parameter the gains came from (None when all were given); design: the rule used;
    psi_max: optional stated bound on |psi| (rad/s^2), only used by :meth:`warnings`.
    """

    k1: float
    k2: float
    alpha3: float
    eps0: float = 1.0
    J: float = J_TABLE1
    B: float = B_TABLE1
    lam: float | None = None
    design: str = "paper"
    psi_max: float | None = None
    printed: tuple[str, ...] = ()

    _derived: ClassVar[tuple[str, ...]] = ("k1", "k2", "alpha3")

    @classmethod
    def from_lambda(cls, lam: float, eps0: float = 1.0, *, J: float = J_TABLE1, B: float = B_TABLE1,
                    design: str = "paper", psi_max: float | None = None) -> SPOGains:
        """Observer gains from lam by the ``design`` rule ("paper": Eq. 47 corrected; "plant-aware")."""
        k1, k2, alpha3 = observer_gains(lam, eps0, design, J, B)
        return cls(k1=k1, k2=k2, alpha3=alpha3, eps0=eps0, J=J, B=B, lam=lam, design=design,
                   psi_max=psi_max)

    @classmethod
    def _derive(cls, lam, given):
        return _derive_observer(lam, cls._defaults(given), given)


@dataclass(frozen=True)
class SMCGains(_Gains):
    """Gains of the full-state SMC: s = e' + c*e, u = J*(-K*sat(s/eps_c) + xd'' - c*e') + B*x'.

    K (rad/s^2): switching gain; c (1/s): surface slope; eps_c (rad/s): boundary layer (0: sign());
    J, B: nominal plant; lam: design parameter (None when not used); psi_max: optional |psi| bound.
    """

    K: float
    c: float
    eps_c: float = 1.0
    J: float = J_TABLE1
    B: float = B_TABLE1
    lam: float | None = None
    psi_max: float | None = None

    _derived: ClassVar[tuple[str, ...]] = ("K", "c")

    @classmethod
    def from_lambda(cls, lam: float, eps_c: float = 1.0, *, J: float = J_TABLE1, B: float = B_TABLE1,
                    psi_max: float | None = None) -> SMCGains:
        """K = lam*eps_c, c = lam (Eq. 47's controller part)."""
        return cls(K=switching_gain(lam, eps_c), c=lam, eps_c=eps_c, J=J, B=B, lam=lam, psi_max=psi_max)

    @classmethod
    def _derive(cls, lam, given):
        d = cls._defaults(given)
        return dict(K=d["K"] if "K" in given else switching_gain(lam, d["eps_c"]), c=lam)


@dataclass(frozen=True)
class PDSMCGains(_Gains):
    """Gains of the full-state PDSMC: s = kd*e' + kp*e, u = J*(-(K'/kd)*sat(s/eps_c) + xd'' - (kp/kd)*e')
    + B*x' (Eq. 35 corrected).

    K: the switching gain K' (rad/s^2; named ``K`` in files); kp (1/s), kd: surface gains; eps_c: boundary
    layer on the raw s = kd*e' + kp*e (0: sign()); J, B, lam, psi_max as for :class:`SMCGains`.
    """

    K: float
    kp: float
    kd: float = 0.5
    eps_c: float = 1.0
    J: float = J_TABLE1
    B: float = B_TABLE1
    lam: float | None = None
    psi_max: float | None = None

    _derived: ClassVar[tuple[str, ...]] = ("K", "kp")

    @classmethod
    def from_lambda(cls, lam: float, kd: float = 0.5, eps_c: float = 1.0, *, J: float = J_TABLE1,
                    B: float = B_TABLE1, psi_max: float | None = None) -> PDSMCGains:
        """K' = lam*eps_c, kp = kd*lam (Table 4 literally; NOT matched to SMCGains.from_lambda, see
        :meth:`matched`)."""
        K = switching_gain(lam, eps_c)
        return cls(K=K, kp=check_finite("kd", kd) * lam, kd=kd, eps_c=eps_c, J=J, B=B, lam=lam,
                   psi_max=psi_max)

    @classmethod
    def _derive(cls, lam, given):
        d = cls._defaults(given)
        return dict(K=d["K"] if "K" in given else switching_gain(lam, d["eps_c"]),
                    kp=check_finite("kd", d["kd"]) * lam)

    def matched(self) -> SMCGains:
        """The SMC that gives exactly the same torques: SMC(K = K'/kd, c = kp/kd, eps_c/kd)."""
        kd = self.kd
        return SMCGains(K=self.K / kd, c=self.kp / kd, eps_c=self.eps_c / kd, J=self.J, B=self.B,
                        lam=self.lam, psi_max=self.psi_max)


class _ObserverLawGains(_Gains):
    """What the gains of the observer laws (SMCSPO, PDSMCSPO) share: their observer part."""

    def observer(self) -> SPOGains:
        """The observer part as :class:`SPOGains`."""
        return SPOGains(k1=self.k1, k2=self.k2, alpha3=self.alpha3, eps0=self.eps0, J=self.J, B=self.B,
                        lam=self.lam, design=self.design, psi_max=self.psi_max, printed=self.printed)


@dataclass(frozen=True)
class SMCSPOGains(_ObserverLawGains):
    """Gains of SMCSPO (Eqs. 17, 24, 60-62 corrected): SMC surface (K, c, eps_c) plus the observer
    (k1, k2, alpha3, eps0) and the nominal plant (J, B). ``design`` names the observer rule used."""

    K: float
    c: float
    k1: float
    k2: float
    alpha3: float
    eps0: float = 1.0
    eps_c: float = 1.0
    J: float = J_TABLE1
    B: float = B_TABLE1
    lam: float | None = None
    design: str = "paper"
    psi_max: float | None = None
    printed: tuple[str, ...] = ()

    _derived: ClassVar[tuple[str, ...]] = ("K", "c", "k1", "k2", "alpha3")

    @classmethod
    def from_lambda(cls, lam: float, eps0: float = 1.0, eps_c: float = 1.0, *, J: float = J_TABLE1,
                    B: float = B_TABLE1, design: str = "paper", psi_max: float | None = None) -> SMCSPOGains:
        """Eq. 47 corrected: K = lam*eps_c, c = lam, observer by ``design`` ("paper" or "plant-aware")."""
        K = switching_gain(lam, eps_c)
        k1, k2, alpha3 = observer_gains(lam, eps0, design, J, B)
        return cls(K=K, c=lam, k1=k1, k2=k2, alpha3=alpha3, eps0=eps0, eps_c=eps_c, J=J, B=B,
                   lam=lam, design=design, psi_max=psi_max)

    @classmethod
    def table4(cls, *, J: float = J_TABLE1, B: float = B_TABLE1) -> SMCSPOGains:
        """Table 4, SMCSPO column (rows 6-7 swapped back): lam = 30, eps0 = eps_c = 1, k1 = 90,
        k2 = 2700, alpha3 = sqrt(10) = 3.16, K = 30, c = 30. Breaks Eq. 26 (see :meth:`warnings`)."""
        return cls.from_lambda(30.0, 1.0, 1.0, J=J, B=B, design="paper")

    @classmethod
    def _derive(cls, lam, given):
        d = cls._defaults(given)
        obs = _derive_observer(lam, d, given)
        return dict(K=d["K"] if "K" in given else switching_gain(lam, d["eps_c"]), c=lam, **obs)


@dataclass(frozen=True)
class PDSMCSPOGains(_ObserverLawGains):
    """Gains of PDSMCSPO (Eqs. 36, 40, 60, 63-64 corrected): PD surface (K', kp, kd, eps_c; K' named
    ``K``) plus the observer (k1, k2, alpha3, eps0) and the nominal plant (J, B)."""

    K: float
    kp: float
    k1: float
    k2: float
    alpha3: float
    kd: float = 0.5
    eps0: float = 1.0
    eps_c: float = 1.0
    J: float = J_TABLE1
    B: float = B_TABLE1
    lam: float | None = None
    design: str = "paper"
    psi_max: float | None = None
    printed: tuple[str, ...] = ()

    _derived: ClassVar[tuple[str, ...]] = ("K", "kp", "k1", "k2", "alpha3")

    @classmethod
    def from_lambda(cls, lam: float, kd: float = 0.5, eps0: float = 1.0, eps_c: float = 1.0, *,
                    J: float = J_TABLE1, B: float = B_TABLE1, design: str = "paper",
                    psi_max: float | None = None) -> PDSMCSPOGains:
        """Table 4 literally: K' = lam*eps_c, kp = kd*lam, observer by ``design``. NOT matched to
        :meth:`SMCSPOGains.from_lambda` with the same eps_c (its match is K = lam*eps_c/kd, eps_c/kd)."""
        K = switching_gain(lam, eps_c)
        k1, k2, alpha3 = observer_gains(lam, eps0, design, J, B)
        return cls(K=K, kp=check_finite("kd", kd) * lam, k1=k1, k2=k2, alpha3=alpha3, kd=kd, eps0=eps0,
                   eps_c=eps_c, J=J, B=B, lam=lam, design=design, psi_max=psi_max)

    @classmethod
    def table4(cls, *, J: float = J_TABLE1, B: float = B_TABLE1) -> PDSMCSPOGains:
        """Table 4, PDSMCSPO column (rows 6-7 swapped back): lam = 30, eps0 = eps_c = 1, k1 = 90,
        k2 = 2700, alpha3 = 3.16, K' = 30, kd = 0.5, kp = 15. Breaks Eq. 42 (see :meth:`warnings`)."""
        return cls.from_lambda(30.0, 0.5, 1.0, 1.0, J=J, B=B, design="paper")

    @classmethod
    def _derive(cls, lam, given):
        d = cls._defaults(given)
        obs = _derive_observer(lam, d, given)
        return dict(K=d["K"] if "K" in given else switching_gain(lam, d["eps_c"]),
                    kp=check_finite("kd", d["kd"]) * lam, **obs)

    def matched(self) -> SMCSPOGains:
        """The SMCSPO that gives exactly the same torques: K = K'/kd, c = kp/kd, eps_c/kd, same observer."""
        kd = self.kd
        return SMCSPOGains(K=self.K / kd, c=self.kp / kd, k1=self.k1, k2=self.k2, alpha3=self.alpha3,
                           eps0=self.eps0, eps_c=self.eps_c / kd, J=self.J, B=self.B, lam=self.lam,
                           design=self.design, psi_max=self.psi_max, printed=self.printed)


__all__ = [
    "B_TABLE1", "DESIGNS", "J_TABLE1", "ObserverGains", "PDSMCGains", "PDSMCSPOGains", "SMCGains",
    "SMCSPOGains", "SPOGains", "PRINTED", "observer_gains", "observer_polynomial", "paper_observer_gains",
    "plant_aware_observer_gains", "psi_hat_over_disturbance", "psi_hat_over_psi", "switching_gain",
]
