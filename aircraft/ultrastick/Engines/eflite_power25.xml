<?xml version="1.0"?>
<!--
  E-flite Power 25 brushless outrunner on a 3S LiPo, as JSBSim's <brushless_dc_motor>
  (Drela's three-constant motor model; throttle scales the applied voltage).

  Sources and assumptions:
  - velocityconstant 870 RPM/V: E-flite's published Kv for the Power 25 (UMN OpenFlight
    lists the motor as E-flite Power 25).
  - maxvolts 11.1 V: 3S LiPo nominal voltage (UMN flies the 25e on 3S); assumption.
  - coilresistance 0.06 ohm (winding plus ESC and battery) and noloadcurrent 1.5 A:
    assumed typical values for a 25-size outrunner. With the APC 12x6E they give
    about 240 W shaft power static at full throttle, the figure UMN measured
    (P = 174.46 dt^2 + 70.135 dt - 4.39 W at dt = 1, aircraft-data.md), and a
    static speed near 7,000 RPM, inside the 12,000 RPM limit.
  The brushless model starts cleanly from rest (no NaN), unlike <electric_engine>.
-->
<brushless_dc_motor name="E-flite Power 25">
  <velocityconstant> 870 </velocityconstant>
  <coilresistance> 0.06 </coilresistance>
  <noloadcurrent> 1.5 </noloadcurrent>
  <maxvolts> 11.1 </maxvolts>
</brushless_dc_motor>
