<?xml version="1.0"?>
<!--
  APC 12x6E propeller for the Ultra Stick 25e (UMN UAV Lab configuration).

  Sources and assumptions:
  - Diameter 12 in: UMN OpenFlight UltraStick25e_config.m (APC 12x6E).
  - C_THRUST: CT(J=0) = 0.109 and zero thrust at J = 0.74 (aircraft-data.md, UMN
    OpenFlight propeller data). Between them the curve is taken as the straight
    line CT = 0.109 (1 - J / 0.74), the simplest shape the two published numbers fix
    (a quadratic, steeper near cruise, over-damped the phugoid: zeta 0.42 vs UMN's 0.24).
  - C_POWER: assumed CP = 0.048 - 0.04 J^2 (APC 12x6E static CP is about 0.045-0.05);
    gives a propeller efficiency of about 0.53 at the 17 m/s cruise point (J = 0.62).
  - ixx 1.5e-3 kg m^2: an EFFECTIVE rotating inertia, about 5x the blade's own
    (40 g blade: (1/12) m D^2 = 3.1e-4 kg m^2). JSBSim's trim (FGPropulsion::GetSteadyState)
    marches the propeller speed with fixed 0.5 s explicit steps; with the true inertia
    that march oscillates and the trim fails ("udot doesn't appear to be trimmable").
    The larger inertia makes the march converge; the cost is a propeller-speed time
    constant of about 0.5 s instead of 0.1 s, which only slows the throttle response
    slightly (the rigid-body modes are computed at fixed throttle).
  Beyond J = 0.8 the propeller windmills (negative thrust), which keeps the table
  well behaved if the aircraft dives with the throttle closed.
-->
<propeller name="APC 12x6E">
  <ixx unit="KG*M2"> 1.5e-3 </ixx>
  <diameter unit="IN"> 12 </diameter>
  <numblades> 2 </numblades>
  <constspeed> 0 </constspeed>
  <table name="C_THRUST" type="internal">
    <tableData>
      0.00   0.1090
      0.10   0.0943
      0.20   0.0795
      0.30   0.0648
      0.40   0.0501
      0.50   0.0354
      0.60   0.0206
      0.70   0.0059
      0.74   0.0000
      0.80   -0.0088
      1.00   -0.0383
      1.50   -0.1119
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
