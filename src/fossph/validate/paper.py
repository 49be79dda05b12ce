"""The paper's own numbers (Jiang, Ouyang et al., Acta Phys. Sin. 60 (2011) 090206).

These are the only numbers typed into the validation report, and every one is shown there
labelled as the paper's. Keys are the paper's sizes and times. The cases' parameters (particles,
steps, walls, materials) are :mod:`fossph.paper_cases`.
"""

from __future__ import annotations

from ..paper_cases import LINEAR_1D, PLATE

#: Table 1: ``|error|`` of FO-SSPH at x = 0.5, case 1 (N particles, uniform, dt = 1e-4)
TABLE1 = {
    21: {0.02: 0.00488063, 0.05: 0.00141239, 0.1: 0.00087740, 0.5: 0.00017878},
    41: {0.02: 0.00139862, 0.05: 0.00022943, 0.1: 0.00032239, 0.5: 0.00003967},
    81: {0.02: 0.00044263, 0.05: 0.00002418, 0.1: 0.00014297, 0.5: 0.00001415},
    121: {0.02: 0.00026292, 0.05: 0.00000732, 0.1: 0.00007688, 0.5: 0.00001022},
}
TABLE1_TIMES = LINEAR_1D.times

#: Table 2: centre temperature of the plate [C] (FO-SSPH 81 x 81, h = 1.1 d0, dt = 1e-4 s)
TABLE2_TIMES = PLATE.times
TABLE2 = {
    "FO-SSPH": dict(zip(TABLE2_TIMES, (0.00, 0.358, 80.69, 154.93, 199.96, 199.98))),
    "EFG": dict(zip(TABLE2_TIMES, (0.00, 0.365, 80.72, 154.87, 199.95, 199.98))),
    "FEM": dict(zip(TABLE2_TIMES, (0.00, 0.335, 80.87, 155.06, 200.12, 200.30))),
}
#: the steady centre value the paper quotes from Holman's series (eq. 25)
TABLE2_STEADY = 200.0

#: Table 3: mean CPU seconds per time step, dual-core Pentium 4
TABLE3_SIZES = (21, 41, 81)
TABLE3 = {
    "FO-SSPH": dict(zip(TABLE3_SIZES, (0.082, 0.335, 3.812))),
    "EFG": dict(zip(TABLE3_SIZES, (0.952, 23.210, 1223.322))),
    "FEM": dict(zip(TABLE3_SIZES, (0.470, 18.561, 999.211))),
}
