<?xml version="1.0"?>
<!--
  15x8E-class propeller for Sindy (one per engine). ASSUMED: no measured data.

  Assumptions (aircraft-data.md: "installed about 2 x 650 W with 13-16 in propellers"):
  - Diameter 15 in (middle of the 13-16 in range).
  - C_THRUST, C_POWER: the same non-dimensional curves as encsim's APC 12x6E
    (aircraft/ultrastick/Engines/apc_12x6e.xml: CT(0) 0.109, zero thrust at J 0.74),
    i.e. a geometrically similar propeller; at the 20 m/s cruise point (J = 0.60) each
    propeller gives the 6.2 N half of the cruise drag for about 220 W shaft power
    (efficiency 0.56), so about 440 W in all, matching the 450 W estimate.
  - ixx 6e-3 kg m^2: an EFFECTIVE rotating inertia, about 8x the blade's own
    (60 g blade: (1/12) m D^2 = 7e-4 kg m^2), so that JSBSim's trim (which marches the
    propeller speed with fixed 0.5 s explicit steps in FGPropulsion::GetSteadyState)
    converges; it slows the propeller-speed response to a time constant of about 0.5 s.
  Beyond J = 0.8 the propeller windmills (negative thrust), which keeps the table
  well behaved if the aircraft dives with the throttle closed.
-->
<propeller name="15x8E (assumed)">
  <ixx unit="KG*M2"> 6e-3 </ixx>
  <diameter unit="IN"> 15 </diameter>
  <numblades> 2 </numblades>
  <constspeed> 0 </constspeed>
  <table name="C_THRUST" type="internal">
    <tableData>
      0.00   0.1090
      0.10   0.1027
      0.20   0.0937
      0.30   0.0822
      0.40   0.0680
      0.50   0.0512
      0.60   0.0317
      0.70   0.0096
      0.74   0.0000
      0.80  -0.0142
      1.00  -0.0540
      1.50  -0.1200
    </tableData>
  </table>
  <table name="C_POWER" type="internal">
    <tableData>
      0.00   0.0480
      0.10   0.0476
      0.20   0.0464
      0.30   0.0444
      0.40   0.0416
      0.50   0.0380
      0.60   0.0336
      0.70   0.0284
      0.80   0.0224
      1.00   0.0080
      1.50  -0.0300
    </tableData>
  </table>
</propeller>
