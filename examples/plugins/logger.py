"""Plugin: a logger in the control loop (the original tutorial's ``ex:Logger``).

A cycle hook is a Jinja2 fragment of C statements that the sim target's ``main`` runs in
every cycle after the controller and before the command is written. This one prints the
time, the measured positions and the command every ``EVERY`` cycles to standard output.
The same mechanism adds robot-interface behaviour (a command filter, sensor
quantization, …): the fragment may read ``sim.meas_q``/``sim.meas_qd`` and change ``tau``.
"""

from __future__ import annotations

EVERY = 1000

FRAGMENT = """\
if (k % {{ every }} == 0) { /* logger plugin */
    int j_;
    printf("log: t=%.3f q=", (double)k * step);
    for (j_ = 0; j_ < DOF; j_++) printf(j_ ? ",%.6f" : "%.6f", sim.meas_q[j_]);
    printf(" tau=");
    for (j_ = 0; j_ < DOF; j_++) printf(j_ ? ",%.6f" : "%.6f", tau[j_]);
    printf("\\n");
}
"""


def register(api):
    api.cycle_hook(FRAGMENT.replace("{{ every }}", str(EVERY)))
