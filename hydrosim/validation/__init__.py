"""Cross-tool validation: hydrosim's hydraulics against another simulator's reference traces (Hopsan).

- :mod:`~hydrosim.validation.rule`: Hopsan's acceptance rule (pointwise relative error against a tolerance);
- :mod:`~hydrosim.validation.cases`: the component cases and the case description (:class:`Case`);
- :mod:`~hydrosim.validation.servo`: the Position Servo on the bundled slide-joint model (MuJoCo);
- :mod:`~hydrosim.validation.servo_tlm`: the Position Servo from TLM components, stepped as Hopsan steps it;
- :mod:`~hydrosim.validation.cylinder_q`: HydraulicCylinderQTest2 (valve, volumes, Q-type piston), lumped and TLM;
- :mod:`~hydrosim.validation.validate`: the ``hydrosim validate`` command, its report and figures;
- ``data/``: the sampled reference points with their source (docs/validation.md, "Sources and licence").

This module stays light (the command line builds its parser from it without importing MuJoCo).
"""

from __future__ import annotations

#: the bundled cases, in the order they run (hydrosim.validation.validate.CASES)
CASE_KEYS = ("position_servo", "valve43", "fixed_pump", "relief_valve", "cylinder_q")


def configure_parser(p) -> None:
    """The options of ``hydrosim validate``."""
    p.add_argument("--out", help="output directory (default runs/validation/; the committed one: docs/validation)")
    p.add_argument("--force", action="store_true", help="replace an existing output directory")
    p.add_argument("--case", action="append", choices=CASE_KEYS, help="run only this case (repeatable)")
    p.add_argument("--experiments", action="store_true",
                   help="also run the experiments that size each difference (several minutes more)")
