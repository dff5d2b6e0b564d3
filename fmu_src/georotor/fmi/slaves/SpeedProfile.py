"""SpeedProfile.fmu: a drive following a speed table, with its shaft angle and unbalance.

Why this source: a system simulator rarely spins a rotor at one constant speed. The speed comes
from a drive or a test plan (run-up through the critical speed, coast-down, a measured
profile), and a table is how such profiles are exchanged. The rotor then needs the shaft
angle phi, not only the speed: here it is the exact integral of the table's speed, so no
integration error enters the unbalance phase however long the run.

    phi'(t)  piecewise linear through (t_i, w_i), constant w_0 before t_0 and w_n after t_n,
    phi(t)   = phi0 + integral_0^t phi'   (piecewise quadratic, exact),
    phi''(t) = slope of the current segment (0 outside the table),
    F1 = -epsilon (phi'^2 cos phi + phi'' sin phi),  F2 = epsilon (phi'^2 sin phi - phi'' cos phi),
    Ft1 = -epsilon phi'' sin phi,  Ft2 = -epsilon phi'' cos phi   (the tangential part of F).

``table``: rows 'time speed' separated by ';' or newlines, values by ',' or blanks, times
strictly increasing, e.g. the default '0 0.5; 200 1.5' (a run-up of the paper's rotor through
its critical speed sqrt(k/m) = 1 rad/s at t = 100 s, then held at 1.5 rad/s).

Connect like UnbalanceForcing.fmu: phi, phi_dot (and Ft1, Ft2 for the tangential force) ->
JeffcottRotor drive inputs, or F1, F2 -> the rotor's force inputs. This class only maps FMI
variables to a :class:`georotor.rotor.sources.UnbalanceSource` with a
:class:`georotor.rotor.sources.SpeedTable`.
"""

from __future__ import annotations

from ...rotor.sources import UNBALANCE, SpeedTable, UnbalanceSource, parse_table
from ..shaft import ShaftSource

DEFAULT_TABLE = "0 0.5; 200 1.5"
# The longest table: 16 Mi characters, a million rows of 16 characters (a measured profile
# at 1 kHz for 17 minutes); its FMU state blob may then reach 12 times that (fmi.state).
TABLE_MAX_LENGTH = 1 << 24


class SpeedProfile(ShaftSource):
    description_text = ("Drive following a speed table: exact shaft angle, speed and "
                        "unbalance force")
    default_start, default_stop, default_step = 0.0, 300.0, 0.1
    # The last table checked and its rows (parse_table): a table is read once per string, not
    # in the check and again in build (a setFMUstate does both; a state deserialized and then
    # set is checked twice with the same string).
    _parsed: tuple = (None, None)

    def _table(self, text: str) -> str:
        if text is not self._parsed[0]:
            self._parsed = (text, parse_table(text))  # raises GeorotorError naming the row
        return text

    def declare(self) -> None:
        P = self.parameter
        P("table", DEFAULT_TABLE, "shaft speed table 'time speed; time speed; ...' [s, rad/s], "
          "linear in between, held outside", None, self._table, type="String",
          max_length=TABLE_MAX_LENGTH)
        P("phi0", 0.0, "shaft angle at t = 0", "rad", UNBALANCE["phi0"])
        P("epsilon", 0.1, "unbalance m e (eccentric mass times eccentricity)", "kg.m",
          UNBALANCE["epsilon"])
        self.declare_outputs("shaft angle (exact integral of the speed table)",
                             "shaft speed from the table",
                             "angular acceleration (slope of the current table segment)")

    def build(self) -> UnbalanceSource:
        v = self.v
        self._table(v("table"))  # (the start value was never checked)
        return UnbalanceSource(SpeedTable(*self._parsed[1], phi0=v("phi0")), v("epsilon"),
                               self.time)
