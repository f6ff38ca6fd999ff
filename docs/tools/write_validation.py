"""Write docs/validation.md: the prose here, every number from the committed report (docs/validation/report.json,
made by ``hydrosim validate --out docs/validation --force --experiments``) and the parameter tables from the
cases' own lists, so the page and the run say the same thing (``tests/test_validation.py`` checks the
committed page is what this makes).

    python docs/tools/write_validation.py
"""

from __future__ import annotations

import json
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PAGE = ROOT / "docs" / "validation.md"
REPORT = ROOT / "docs" / "validation" / "report.json"
sys.path.insert(0, str(ROOT))

CASES_TABLE = (
    ("position_servo", "Models/Example Models/Position Servo.hmf",
     "4/3 servo valve, double-acting cylinder on a 100 kg mass with a 100 N/m spring, fixed pump with relief "
     "valve and volume, PI position loop on a step (MuJoCo: the bundled slide-joint model `models/slide/slide.xml`)"),
    ("valve43", "Hydraulic43ValveTest.hmf", "the 4/3 valve's four edges between pressure sources, spool on a ramp"),
    ("fixed_pump", "HydraulicFixedDisplacementPumpTest.hmf",
     "the fixed pump between two volumes and a laminar orifice, speed ramp through zero, cavitation at both ends"),
    ("relief_valve", "Models/Example Models/Pressure Relief Valve Characteristics.hmf",
     "the relief valve on a volume fed at a constant flow, a turbulent orifice whose area steps (from Hopsan's "
     "example validations, an `.hvc` of version 0.1: the same rule)"),
)

INTRO = """\
# hydrosim against Hopsan's reference traces

Every other check of hydrosim's hydraulics compares it with itself (a Radau re-integration of its own
equations) or with closed forms. This page compares it with another simulator: Hopsan (Linköping
University's fluid-power simulator, the public repository Hopsan/hopsan), through the reference traces
Hopsan keeps for its own regression tests. Hopsan itself is not run: the comparison is against its
committed traces. `hydrosim validate` runs every case, prints per variable the error by Hopsan's own rule
and pass or fail, writes `report.json`, `report.md` and the figures, and exits 1 when a case fails. The
committed run is [validation/report.md](validation/report.md); every number below comes from its
`report.json` (this page is generated from it by `docs/tools/write_validation.py`).

    hydrosim validate --out docs/validation --force --experiments

## What was compared

{cases}

Sources and licence. The reference points (`hydrosim/validation/data/<case>.json`) are the values of
Hopsan's `.hvd` reference files, every row, with the variable names, columns and tolerances of the `.hvc`
files, at the commit named in each file and in the report. Hopsan/hopsan's `Models` folder states no
licence of its own (its README licenses the core and component library under Apache-2.0 and the GUI under
GPL-3.0), so hydrosim ships none of Hopsan's files: only these values and the models' parameter values
(the tables below), as facts with their source.

Three component tests are compared, two from `Models/Component Test Validations/` and the relief valve
from `Models/Example Models Validations/`. Not compared (left for later): `HydraulicLineTest` (its `.hvd`
was regenerated in 2015 after a model change that the committed model does not show; its flow source
gives 1e-3 m^3/s in the reference though its input step is 1e-5, so the model that made the trace is not
the one committed) and the transmission line it tests; `HydraulicCylinderQTest` (many components around
three cylinder types).
"""

RULE = """\
## The rule

Hopsan's validation (HopsanCLI: `ModelValidation.cpp`, which reads a `.hvc`; `compareVectors` in
`CliUtilities.cpp`) interpolates the reference linearly at every logged time of the simulation (held at its
first and last value outside its range) and fails a variable when at **any** sample
|1 - sim/ref| > tolerance, except at samples where |sim| < 1e-100 or |ref| < 1e-10, which are not tested.
Every variable here has tolerance 0.01. `hydrosim.validation.rule` is that rule; hydrosim's trace (fixed
step h) is interpolated linearly at the reference's times, which are Hopsan's logged times.

The rule was written to compare Hopsan with itself. Across two simulators it is strict where a variable
passes through zero: near a zero crossing any absolute difference is a large relative one. The tables
therefore give, beside the verdict, the worst and the median relative error and the number of samples out
of tolerance. A failure is reported as a finding, with the experiment that sizes its cause; no tolerance
was changed.
"""

COMPONENTS = """\
## The components

hydrosim's valve-cylinder (`ValveCylinderParams`, [valve_cylinder.md](valve_cylinder.md)) is specified
the way a robot's servo valve is (rated flow per edge at a rated pressure drop, normalised spool) and its
power unit ([hydraulics.md](hydraulics.md)) has a pressure-compensated pump. Hopsan's models specify their
parts differently, so `hydrosim/core/hydraulics/lumped.py` adds components that take those parameters as
they are; none of the existing components changed. Their equations:

- `EdgeValve43`: four metering edges, opening = max(+-x_v - x_edge, 0) (+ for P-A and B-T, - for P-B and
  A-T; a negative overlap x_edge is an underlap), flow coefficient C_q f pi d sqrt(2/rho) per metre of
  opening through hydrosim's orifice Q = K o dp (dp^2 + p_cr^2)^(-1/4) (the pure square-root law of Hopsan
  when p_cr = 0, as here); spool x'' = w^2 (sat(u) - x) - 2 delta w x', u clamped to +-x_vmax.
- `FixedPump`: Q = D n/(2 pi) - C_lp (p_out - p_in); at a cavitating port (p at the floor) it draws no more
  oil than flows into that port (`flow_cavitating`).
- `volume_rate`: p' = beta/V (sum of the inflows), held at the floor p_min while the net flow would take it
  lower; `laminar_flow`: Q = K_c (p_1 - p_2).
- `ReliefValve`: a flow-coefficient opening x, Q = x sqrt(p_1 - p_2); static opening
  x_s = (p_1 - p_max)/(C_s + (p_1 - p_2) C_f), C_s = sqrt(p_nom)/k_cs, C_f = 1/(k_cf sqrt(p_nom)),
  p_nom = 7 MPa, clamped to [0, q_nom/sqrt(p_nom)]; x' = (x_s - x)/tau.
- `Chambers`: V_1 = V_01 + A_1 y, V_2 = V_02 + A_2 (S - y), p_1' = beta/V_1 (Q_A - A_1 v - C_l (p_1 - p_2)),
  p_2' = beta/V_2 (Q_B + A_2 v + C_l (p_1 - p_2)), F = A_1 p_1 - A_2 p_2 - B_p v.

Integration. `ros2_step` is the 2-stage Rosenbrock method ROS2 (L-stable, 2nd order, also with an
approximate Jacobian: the Position Servo refreshes its finite-difference Jacobian every 5 steps);
`ros2_step_floor` splits a step where a state would cross its floor (located by regula falsi) so that a
cavitating volume lands on it instead of being clamped, which would create oil. In the Position Servo,
MuJoCo steps the slide joint at h; each step the hydraulic state is advanced over the same h with the
piston's position and velocity at the start of the step, and the cylinder force at the end is applied along
the joint (`qfrc_applied`) for the mechanics step. Hopsan instead connects its components by transmission
line elements (TLM): each capacitive component (volume, cylinder chamber) is a wave impedance
Z_c = beta dt/(V (1 - alpha)) with a one-step delay, each resistive component (valve, pump, orifice)
solves against those impedances, signals and spools are discretised by the bilinear transform, all at one
fixed step. These are the differences by construction the experiments below size.
"""


def render() -> str:
    from hydrosim.validation.validate import (
        CASES,
        experiments_table,
        parameter_table,
        relief_table,
        results_table,
        servo_table,
    )

    report = json.loads(REPORT.read_text())
    r = report["cases"]["position_servo"]["rise_delay"]
    rise = f"{abs(r['hopsan'] - r['hydrosim']) * 1e3:.1f}"
    cutoff = f"{0.01 / report['cases']['relief_valve']['experiments']['hopsan_cutoff']['options']['relief']['tau']:.2g}"
    servo_ex = report["cases"]["position_servo"]["experiments"]["hopsan_relief_cutoff"]
    servo_cutoff = f"{1e-3 / servo_ex['options']['relief']['tau']:.2g}"
    pump_median = f"{max(v['median'] for v in report['cases']['fixed_pump']['variables'].values()):.2g}"
    cases = "\n".join(["| case | Hopsan model | what it exercises |", "|---|---|---|"]
                      + [f"| `{k}` | `{m}` | {w} |" for k, m, w in CASES_TABLE])
    out = [INTRO.replace("{cases}", cases), RULE, "## Verdicts", "", results_table(report), "",
           "Figures (left: Hopsan's trace and hydrosim's; right: |1 - sim/ref| at every tested sample against "
           "the tolerance):", ""]
    for key in report["cases"]:
        out += [f"![{key}](validation/figures/{key}.png)", ""]
    out += [textwrap.dedent("""\
        ## Position Servo

        The model, component by component, from Hopsan's parameters (`hydrosim/validation/servo.py`):
        """), parameter_table(CASES["position_servo"]), "", textwrap.dedent("""\
        What agrees and what does not. The step response has the same shape: rise, overshoot and settling
        lie on top of each other in the figure, and in the first transient the median error is within the
        tolerance. Past the first overshoot the loop does not settle: the valve's overlap (0.1 mm on every
        edge) is a dead band, and with integral action the spool hunts across it, in Hopsan and in hydrosim.
        The rule compares the two hunting cycles sample by sample; their phases drift apart, and the spool
        position, which crosses zero many times a second, fails at almost every sample.
        """), servo_table(report), "", textwrap.dedent(f"""\
        What the experiments show (table "Experiments" below):

        - hydrosim's own step is not the cause: at half the step hydrosim agrees with itself in position to
          a median far below the tolerance, while its difference to Hopsan stays as it was. Its spool
          position, judged by the same rule against itself at the two steps, fails too: the hunting is a
          limit cycle whose phase moves with any small change.
        - The {rise} ms difference in the rise after the set-point step at 1 s is the phase of the hunting at
          the moment of the step: moving the step within one hunting period moves hydrosim's rise delay over a
          range that contains Hopsan's (phase table above).
        - The one-step delay with which Hopsan's valve reads its input (found in the valve case below) does
          not explain the larger hunting of Hopsan: delaying hydrosim's valve command by one step changes its
          hunting only slightly.
        - Hopsan's relief valve filters its opening with the cut-off (1 + b_2/b_1)/tau, b_2 growing with the
          TLM impedance of the supply volume ({servo_cutoff} times faster here): hydrosim's poppet with that
          time constant hunts as before (table), so the relief's dynamics are not the cause either.
        - Not explained: Hopsan's hunting is larger and slower (RMS and crossings in the hunting table). The
          candidates left are Hopsan's other TLM elements (the one-step delays between valve, cylinder
          chambers, supply volume and mass, the relief valve's wave-variable input, the volume's damping
          factor alpha = 0.3), none of which hydrosim has; sizing them needs Hopsan itself or a TLM rebuild in
          hydrosim, left for later.

        ## Hydraulic43ValveTest
        """), parameter_table(CASES["valve43"]), "", textwrap.dedent("""\
        The flows at P and T pass; the flows at A and B fail at the samples around x_v = 0, where the two
        underlapped edges of a port carry nearly equal and opposite flows and the port's flow crosses zero.
        The experiment: hydrosim's valve with Hopsan's discretisation, that is its spool through the bilinear
        transform of the same transfer function at Hopsan's 1 ms step and its command read one step late,
        passes every variable at every sample. hydrosim's ROS2 at 1 ms or the bilinear spool alone do not. So
        the edge equations agree with Hopsan's; the difference is a time shift of about one Hopsan step in the
        spool position (1 ms at 2 mm/s is 2 um of opening), which the rule sees only where a flow is near zero.

        ## HydraulicFixedDisplacementPumpTest
        """), parameter_table(CASES["fixed_pump"]), "", textwrap.dedent(f"""\
        The pressures agree to a median relative error of {pump_median} over the whole ramp, through both
        cavitation phases; the samples out of tolerance are the few just above the cavitation floor, where a
        small absolute difference is more than 1 %. A difference by construction not sized here: Hopsan's
        pump solves its flow against the TLM impedances of the volumes,
        Q = (D n/(2 pi) + C_lp (c_1 - c_2))/((Z_c1 + Z_c2) C_lp + 1), which hydrosim's lumped volumes do not
        have. The experiment at a tenth of Hopsan's step: the samples out of tolerance become fewer (table
        "Experiments"), so part of the difference near the floor is where within a step each simulator lands
        on it; the rest does not move with hydrosim's step. Oil is
        conserved at either step: the two pressures add up to their starting 2e5 Pa throughout
        (tests/test_validation.py checks it).

        ## Pressure Relief Valve Characteristics
        """), parameter_table(CASES["relief_valve"]), "", textwrap.dedent("""\
        After the first tens of milliseconds the pressure agrees well inside the tolerance, through the
        orifice's area step at 0.5 s too (figure); the samples out of tolerance are in the initial rise.
        There Hopsan's trace jumps in its first step: its volume is a TLM element, whose pressure answers a
        flow at once through its characteristic impedance, p = c + Z_c q, before the waves settle; a lumped
        volume's pressure can only rise at beta/V q. That instantaneous response, computed from Hopsan's own
        formula for Z_c, is of the same order as the excess of Hopsan's first step over hydrosim's (not equal
        to it: the TLM waves already reflect within that step):
        """), relief_table(report), "", textwrap.dedent(f"""\
        The experiments change the poppet: at Hopsan's step, and with the poppet's time constant divided by
        the factor (1 + b_2/b_1) by which Hopsan's relief valve raises its cut-off (b_2 grows with the TLM
        impedance of the volume: {cutoff} times faster here). Neither moves the initial rise, which is the
        volume's, not the poppet's.

        ## Experiments
        """), experiments_table(report), "", COMPONENTS,
        ]
    return "\n".join(out).rstrip("\n") + "\n"


if __name__ == "__main__":
    PAGE.write_text(render())
    print(f"wrote {PAGE.relative_to(ROOT)}")
