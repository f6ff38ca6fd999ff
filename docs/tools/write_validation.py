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
    ("cylinder_q", "HydraulicCylinderQTest2.hmf",
     "the 4/3 valve on a sine, two volumes and a differential piston carrying 0.05 kg from end stop to end stop"),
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

Four component tests are compared, three from `Models/Component Test Validations/` and the relief valve
from `Models/Example Models Validations/`. Not compared: `HydraulicLineTest`. Its model was last changed
on 2014-11-24 and its `.hvd` written on 2014-07-11 and again on 2015-08-21 ("after changes to the model",
a commit that changes no model file); neither version of the trace fits the committed model: its two flow
sources are driven by a step from 1e-5 to 1.1e-5 m^3/s, but the reference's flows are 1e-3 m^3/s from the
second sample on and its pressures 1e4 Pa at a line ended by a 1 MPa source. The model that made the trace
is not in the repository, so that test cannot be used; `HydraulicCylinderQTest2` (a Q-type cylinder, the
other cylinder test whose trace and model were written together, 2014-07-11) is compared instead, with the
TLM components of `hydrosim/core/hydraulics/tlm.py` as the experiment. `HydraulicCylinderQTest` (three
cylinder types side by side, trace regenerated in 2016) is not compared.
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
fixed step. These are the differences by construction the experiments below size; the experiments that
rebuild a model as Hopsan discretises it use the components of the next section.
"""

TLM = """\
## TLM components

`hydrosim/core/hydraulics/tlm.py` holds the fixed-step transmission-line (TLM) components the experiments
rebuild Hopsan's models from, after Hopsan's open-source (Apache-2.0) component library. A node between a
C-type and a Q-type component carries a pressure p, a flow q (positive into the C side), a wave variable c
and a characteristic impedance Z_c, with p = c + Z_c q. Each step every C component computes its waves from
the flows of the step before, then every Q component solves its flows from the new waves.

- `TLMVolume` (n ports): Z_c = n beta dt/(2 V (1 - alpha)); p_mean = mean(c_i + 2 Z_c q_i);
  c_i <- alpha c_i + (1 - alpha)(2 p_mean - c_i - 2 Z_c q_i). The wave takes one step through the volume,
  which is therefore a short line of delay dt; alpha filters the waves.
- `TLMCylinder`: each chamber a 3-port volume (its port, the piston's flow A v, the leakage), its volume
  following the rod; the rod gets the force wave A_1 c_i1 - A_2 c_i2 and impedance A_1^2 Z_c1 + A_2^2 Z_c2
  (+ B_p); a chamber whose port pressure is 0 (cavitating) gives the rod max(c_i, 0) and no impedance, and
  keeps integrating its flows into its waves. alpha = 0.1.
- `TLMSpring`: Z_c = k dt/(1 - alpha), each end's wave is the other end's of the step before plus 2 Z_c
  times that end's velocity.
- `orifice_flow_tlm`: the square-root orifice Q = k sqrt(p_1 - p_2) between two ports, p_1 = c_1 - Z_1 Q,
  p_2 = c_2 + Z_2 Q, solved exactly: Q = k (sqrt(c_1 - c_2 + (Z k/2)^2) - Z k/2), Z = Z_1 + Z_2.
  `valve43_tlm` opens `EdgeValve43`'s four edges with it; a port whose pressure comes out negative is
  solved again against c = 0, Z_c = 0.
- `pump_tlm`: Q = (D n/(2 pi) + C_lp (c_in - c_out))/((Z_in + Z_out) C_lp + 1), limited so that no port
  pressure goes below 0. `ReliefTLM`: the relief valve's static opening from the inlet's wave with
  Hopsan's factors gamma and b_2 (both vanish with Z_c) and the poppet filtered with cut-off
  (1 + b_2/b_1)/tau.
- `TLMMass`, `TLMPistonQ`: m x'' = (wave forces) - (B + sum of the impedances) x' - k x by the bilinear
  transform (`Tustin2` for the position, `Tustin1` for the velocity), the position held within its limits
  with velocity 0 there; the piston's chamber flows -A_1 v and A_2 v.

`tests/test_validation.py` checks the orifice against the square-root law at the ports' pressures, a volume
against beta/V times its inflow, the mass against the parabola, and both rebuilds against Hopsan's traces.
"""


def render() -> str:
    from hydrosim.validation.cylinder_q import RESONANCE_HZ as resonance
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
    servo = report["cases"]["position_servo"]
    sx = servo["experiments"]
    pos_name, xv_name = "Position_Sensor#out#Value", "4_3_Servo_Valve#xv#Value"

    def mm(hunting: list) -> str:  # RMS in the first hunting window, mm
        return f"{hunting[0]['rms_error'] * 1e3:.2f}"

    tlm_pos_worst = f"{sx['tlm']['variables'][pos_name]['worst']:.2g}"
    tlm_xv_failing = sx["tlm"]["variables"][xv_name]["failing"]
    tlm_rms, tlm_fine_rms = mm(sx["tlm"]["hunting"]), mm(sx["tlm_fine"]["hunting"])
    own_rms, hopsan_rms = mm(servo["hunting"]["hydrosim"]), mm(servo["hunting"]["hopsan"])
    hopsan_cross = f"{servo['hunting']['hopsan'][0]['crossings_per_s']:.3g}"
    tlm_cav, own_cav = f"{sx['tlm']['chamber_1_cavitating'][0]:.2f}", f"{servo['chamber_1_cavitating'][0]:.2f}"
    void_rms = mm(sx["chamber_void"]["hunting"])
    void_cross = f"{sx['chamber_void']['hunting'][0]['crossings_per_s']:.3g}"
    void_cav = f"{sx['chamber_void']['chamber_1_cavitating'][0]:.2f}"
    void_rise, hopsan_rise = f"{sx['chamber_void']['rise_delay'] * 1e3:.1f}", f"{r['hopsan'] * 1e3:.1f}"
    tlm_fine_rise = f"{sx['tlm_fine']['rise_delay'] * 1e3:.1f}"
    rl = report["cases"]["relief_valve"]
    rl_name = "Turbulent_Orifice#P2#Pressure"
    rl_tlm, rl_adv = (rl["experiments"][k]["variables"][rl_name] for k in ("tlm", "tlm_advanced"))
    rl_tlm_median, rl_own_median = f"{rl_tlm['median']:.2g}", f"{rl['variables'][rl_name]['median']:.2g}"
    rl_tlm_failing, rl_adv_worst, rl_adv_time = rl_tlm["failing"], f"{rl_adv['worst']:.2g}", f"{rl_adv['worst_time']:g}"
    st = report["cases"]["cylinder_q"]["strokes"]
    cq = report["cases"]["cylinder_q"]
    cqx = cq["experiments"]
    cq_p, cq_v = (f"HydraulicCylinderQTest2${n}_Transducer#out#Value" for n in ("Position", "Velocity"))
    cq_pos_median, cq_vel_median = (f"{cq['variables'][n]['median']:.2g}" for n in (cq_p, cq_v))
    cq_pos_failing, cq_vel_failing = cq["variables"][cq_p]["failing"], cq["variables"][cq_v]["failing"]
    cq_tlm_worst = f"{max(v['worst'] for v in cqx['tlm']['variables'].values()):.2g}"
    cq_fine_pos, cq_fine_vel = (f"{cqx['tlm_fine']['variables'][n]['median']:.2g}" for n in (cq_p, cq_v))
    cq_fine_own_pos, cq_fine_own_vel = (f"{cqx['tlm_fine']['against_default_step'][n]['median']:.2g}"
                                        for n in (cq_p, cq_v))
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
        lie on top of each other in the figure, and in the first transient the position's median error is
        within the tolerance. Past the first overshoot the loop does not settle: the valve's overlap (0.1 mm on every
        edge) is a dead band, and with integral action the spool hunts across it, in Hopsan and in hydrosim.
        The rule compares the two hunting cycles sample by sample; their phases drift apart, and the spool
        position, which crosses zero many times a second, fails at almost every sample. Hopsan's loop hunts
        larger and slower than hydrosim's; the experiments below find why.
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
        - The cause, found by rebuilding the model as Hopsan discretises it: `hydrosim/validation/servo_tlm.py`
          builds the same Position Servo from the TLM components of `hydrosim/core/hydraulics/tlm.py`
          (supply volume, cylinder chambers and spring as C-type elements, valve, pump, relief valve and mass
          as Q-type ones, the spool and the mass by the bilinear transform) and steps it as Hopsan steps a
          model (signals, then every C component, then every Q component; the logged position is the
          sensor's output, read before the mass moves; Hopsan's clock a running sum of its step, so the
          set-point step comes one step after 1 s). At Hopsan's step it gives Hopsan's trace: the position
          passes Hopsan's rule at every sample (worst {tlm_pos_worst}), the relief opening too, the spool fails
          only at {tlm_xv_failing} samples, where it crosses zero, and its hunting RMS and crossings are
          Hopsan's (table).
        - Hopsan's step is not the cause: the TLM rebuild at a tenth of the step (tlm_fine) hunts about as
          much as at Hopsan's ({tlm_fine_rms} against {tlm_rms} mm RMS in the first window), nowhere near
          hydrosim's {own_rms} mm. A TLM model at a small step is a lumped one, so the difference is in an
          equation, not in the discretisation.
        - It is cavitation. In the hunting, chamber 1 of the cylinder is at 0 Pa for {tlm_cav} of the samples
          in the TLM rebuild and for {own_cav} in hydrosim. A TLM chamber keeps integrating its flows into its
          wave variables when its pressure is clipped at 0: the oil missing (the vapour) must flow back before
          the pressure rises again. hydrosim's chamber (`volume_rate` with a floor) is held at 0 and forgets
          the vapour: the pressure rises as soon as oil flows in. With chambers that keep their deficit (state
          integrated without a floor, pressure max(state, 0); the experiment chamber_void) hydrosim hunts
          {void_rms} mm RMS at {void_cross} crossings/s with chamber 1 at 0 Pa for {void_cav} of the samples:
          Hopsan's hunting ({hopsan_rms} mm, {hopsan_cross}/s); its rise delay after the step is {void_rise} ms
          (Hopsan's {hopsan_rise} ms, the TLM rebuild's at the fine step {tlm_fine_rise} ms). What is left
          (a few per cent) is mostly Hopsan's step: the TLM rebuild hunts {tlm_rms} mm at Hopsan's step and
          {tlm_fine_rms} mm at a tenth of it, next to hydrosim's {void_rms} mm.
          hydrosim's default is left as it is: which of the two is right
          depends on how fast the vapour dissolves, which neither model describes; the experiment shows that
          the difference is this choice and how large it is.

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

        The case rebuilt from TLM components (`tlm_relief_model`: the 3-port volume with alpha = 0.1, the flow
        source, the orifice and `ReliefTLM` against its waves) at Hopsan's step follows Hopsan's trace to a
        median of {rl_tlm_median} (hydrosim's lumped run: {rl_own_median}), so the difference after the
        start is Hopsan's discretisation. It fails the same first samples ({rl_tlm_failing}): the rebuild's
        first response comes one step after Hopsan's. Its trace taken one step earlier (tlm_advanced)
        passes every sample (worst {rl_adv_worst} at {rl_adv_time} s, where that shift puts the orifice's
        area step one step early). So Hopsan's trace, made by Hopsan 0.6.0 in 2013, starts one step ahead
        of the rebuild of Hopsan's current components; where that step comes from (a start-up step or a
        start value of that version) is not found here.

        ## HydraulicCylinderQTest2
        """), parameter_table(CASES["cylinder_q"]), "", textwrap.dedent(f"""\
        The piston (0.05 kg, no load) runs from end stop to end stop at up to several m/s; hydrosim's run
        (ROS2 at 1e-4 s: the piston on the oil of the two volumes has a hydraulic resonance of
        {resonance:.0f} Hz, which Hopsan's 1 ms step does not resolve) follows Hopsan's trace to a median
        relative error of {cq_pos_median} in position and {cq_vel_median} in velocity and fails at
        {cq_pos_failing} and {cq_vel_failing} samples. Where Hopsan's piston is at an end stop the two agree
        (failing there: {st[cq_p]['failing_at_stops']} and {st[cq_v]['failing_at_stops']}); every other failing
        sample is during a stroke, where the median error is {st[cq_p]['median_travelling']:.2g} in position
        and {st[cq_v]['median_travelling']:.2g} in velocity. The experiments:

        - The same model from TLM components (`tlm_cylinder_q_model`: the two volumes as C-type elements
          with Hopsan's alpha = 0.1, the piston as Hopsan's Q-type cylinder, the valve's edges against the
          volumes' impedances), at Hopsan's step, passes Hopsan's rule at every sample (worst {cq_tlm_worst}).
        - The TLM rebuild at a hundredth of Hopsan's step moves as far from Hopsan's trace as hydrosim is
          (medians {cq_fine_pos} and {cq_fine_vel}) and close to hydrosim (judged against hydrosim's run:
          medians {cq_fine_own_pos} and {cq_fine_own_vel}, table "Experiments"). So hydrosim and Hopsan
          differ here by Hopsan's 1 ms step, not by an equation.

        ## Experiments
        """), experiments_table(report), "", COMPONENTS, TLM,
        ]
    return "\n".join(out).rstrip("\n") + "\n"


if __name__ == "__main__":
    PAGE.write_text(render())
    print(f"wrote {PAGE.relative_to(ROOT)}")
