<?xml version="1.0"?>
<!--
  Sindy's motor (one of two), JSBSim <brushless_dc_motor>. ASSUMED: no published data.
  Sized from aircraft-data.md ("installed about 2 x 650 W"):
  - maxvolts 22.2 V: 6S LiPo nominal (assumption).
  - velocityconstant 350 RPM/V, coilresistance 0.08 ohm (winding, ESC, battery),
    noloadcurrent 1.0 A: chosen so that with the 15 in propeller the static shaft
    power at full throttle is about 680 W (about 6,800 RPM) and cruise at 20 m/s needs
    a throttle of about 0.73 (headroom for climbs and turns).
-->
<brushless_dc_motor name="Sindy 650 W (assumed)">
  <velocityconstant> 350 </velocityconstant>
  <coilresistance> 0.08 </coilresistance>
  <noloadcurrent> 1.0 </noloadcurrent>
  <maxvolts> 22.2 </maxvolts>
</brushless_dc_motor>
