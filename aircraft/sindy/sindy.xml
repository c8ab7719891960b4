<?xml version="1.0"?>
<!--
  Sindy (the own aircraft): twin-engine camera carrier, 3.5 m span, 11 kg, 20 m/s cruise.
  NO PUBLISHED AERODYNAMIC DATA EXIST: this model is SCALED from the Ultra Stick 25e
  identification (aircraft/ultrastick/ultrastick.xml) and textbook estimates, following the
  proposal in shared docs/aircraft-data.md. Every number below is an ASSUMPTION unless a
  source is named; docs/flight.md lists them with the reasoning.
  Cross-check anchors: Aerosonde (Beard and McLain, 11 kg, S 0.55 m^2, b 2.9 m; CLalpha 5.61),
  ArduPilot's Rascal 110 JSBSim model.
  Sign conventions as in ultrastick.xml (JSBSim's): positive aileron rolls right, positive
  elevator is trailing edge down, positive rudder is trailing edge left (nose left).
  Surfaces +-25 deg (assumed, as the Ultra Stick); the surface rate limit is applied by
  sim/autopilot.py.
-->
<fdm_config name="sindy" version="2.0" release="BETA"
            xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
            xsi:noNamespaceSchemaLocation="http://jsbsim.sourceforge.net/JSBSim.xsd">

  <fileheader>
    <author>encsim</author>
    <description>Sindy, scaled estimate (no identified data)</description>
    <version>1.0</version>
  </fileheader>

  <metrics>
    <!-- b 3.5 m (known). S 1.1 m^2 from 2 m g / (rho V^2 CL) with m 11 kg, V 20 m/s,
         CL 0.4; mean chord S/b = 0.314 m; aspect ratio 11.1. -->
    <wingarea unit="M2"> 1.1 </wingarea>
    <wingspan unit="M"> 3.5 </wingspan>
    <chord unit="M"> 0.314 </chord>
    <htailarea unit="M2"> 0.0 </htailarea>
    <htailarm unit="M"> 0.0 </htailarm>
    <vtailarea unit="M2"> 0.0 </vtailarea>
    <vtailarm unit="M"> 0.0 </vtailarm>
    <!-- Coefficients are about the CG: reference point, CG and eye point coincide. -->
    <location name="AERORP" unit="M"> <x> 0.0 </x> <y> 0.0 </y> <z> 0.0 </z> </location>
    <location name="EYEPOINT" unit="M"> <x> 0.0 </x> <y> 0.0 </y> <z> 0.0 </z> </location>
    <location name="VRP" unit="M"> <x> 0.0 </x> <y> 0.0 </y> <z> 0.0 </z> </location>
  </metrics>

  <mass_balance>
    <!-- Radius-of-gyration scaling from the Ultra Stick (aircraft-data.md); Izz close to
         Ixx + Iyy as for a planar mass distribution; Ixz 0 (assumed symmetric). -->
    <ixx unit="KG*M2"> 2.2 </ixx>
    <iyy unit="KG*M2"> 2.6 </iyy>
    <izz unit="KG*M2"> 4.6 </izz>
    <ixz unit="KG*M2"> 0.0 </ixz>
    <emptywt unit="KG"> 11.0 </emptywt>  <!-- middle of the known 10-12 kg -->
    <location name="CG" unit="M"> <x> 0.0 </x> <y> 0.0 </y> <z> 0.0 </z> </location>
  </mass_balance>

  <ground_reactions>
    <!-- No contact points: encsim flies at height and ends an encounter on ground contact,
         which sim/flight/flight.py Aircraft.diverged_reason ("ground") finds from the airframe's
         rendering geometry (geometry.toml): the lowest of its vertices at or below the terrain.
         JSBSim's contact points would only evaluate their terrain look-ups every tick (9 % of an
         analytic encounter's instructions) to give forces that never act in flight
         (docs/flight.md "Divergence"). -->
  </ground_reactions>

  <propulsion>
    <!-- Twin tractor engines on the wing, 0.6 m either side (assumed), counter-rotating so
         that propeller torque and gyroscopic moments cancel; thrust through the CG height. -->
    <engine file="motor_650w">
      <thruster file="prop_15x8e">
        <location unit="M"> <x> -0.35 </x> <y> -0.6 </y> <z> 0.0 </z> </location>
        <orient unit="DEG"> <pitch> 0.0 </pitch> <roll> 0.0 </roll> <yaw> 0.0 </yaw> </orient>
        <sense> 1 </sense>
      </thruster>
    </engine>
    <engine file="motor_650w">
      <thruster file="prop_15x8e">
        <location unit="M"> <x> -0.35 </x> <y> 0.6 </y> <z> 0.0 </z> </location>
        <orient unit="DEG"> <pitch> 0.0 </pitch> <roll> 0.0 </roll> <yaw> 0.0 </yaw> </orient>
        <sense> -1 </sense>
      </thruster>
    </engine>
  </propulsion>

  <flight_control name="FCS">
    <channel name="Pitch">
      <summer name="fcs/pitch-trim-sum">
        <input>fcs/elevator-cmd-norm</input>
        <input>fcs/pitch-trim-cmd-norm</input>
        <clipto> <min> -1 </min> <max> 1 </max> </clipto>
      </summer>
      <!-- +-25 deg [UMN-cfg] -->
      <aerosurface_scale name="fcs/elevator-control">
        <input>fcs/pitch-trim-sum</input>
        <range> <min> -0.436332 </min> <max> 0.436332 </max> </range>
        <output>fcs/elevator-pos-rad</output>
      </aerosurface_scale>
    </channel>
    <channel name="Roll">
      <summer name="fcs/roll-trim-sum">
        <input>fcs/aileron-cmd-norm</input>
        <input>fcs/roll-trim-cmd-norm</input>
        <clipto> <min> -1 </min> <max> 1 </max> </clipto>
      </summer>
      <aerosurface_scale name="fcs/aileron-control">
        <input>fcs/roll-trim-sum</input>
        <range> <min> -0.436332 </min> <max> 0.436332 </max> </range>
        <output>fcs/aileron-pos-rad</output>
      </aerosurface_scale>
    </channel>
    <channel name="Yaw">
      <summer name="fcs/rudder-command-sum">
        <input>fcs/rudder-cmd-norm</input>
        <input>fcs/yaw-trim-cmd-norm</input>
        <clipto> <min> -1 </min> <max> 1 </max> </clipto>
      </summer>
      <aerosurface_scale name="fcs/rudder-control">
        <input>fcs/rudder-command-sum</input>
        <range> <min> -0.436332 </min> <max> 0.436332 </max> </range>
        <output>fcs/rudder-pos-rad</output>
      </aerosurface_scale>
    </channel>
  </flight_control>

  <aerodynamics>
    <!-- CL(alpha) with CL0 0.25 and CLalpha 5.6 /rad (Helmbold scaling of the Ultra Stick's
         4.58 to AR 11; the Aerosonde has 5.61), linear to 0.13 rad, rounding into
         CLmax 1.2 at 0.21 rad (12 deg), then a plateau and an assumed post-stall fall.
         V_stall = sqrt(2 m g / (rho S CLmax)) = 11.6 m/s at sea level. -->
    <function name="aero/function/cl-alpha">
      <table>
        <independentVar lookup="row">aero/alpha-rad</independentVar>
        <tableData>
          -1.5700  0.0000
          -0.5000 -0.4500
          -0.3000 -0.7000
          -0.2000 -0.7500
          -0.1500 -0.5900
           0.0000  0.2500
           0.1300  0.9780
           0.1700  1.1300
           0.2100  1.2000
           0.2800  1.1500
           0.3500  1.0500
           0.5000  0.9000
           0.8000  0.6000
           1.5700  0.0000
        </tableData>
      </table>
    </function>

    <!-- CLq 6.2 (as the Ultra Stick's 6.16), CLde 0.10 (Ultra Stick 0.0983). -->
    <function name="aero/function/cl-total">
      <sum>
        <property>aero/function/cl-alpha</property>
        <product> <value> 6.2 </value> <property>aero/ci2vel</property> <property>velocities/q-aero-rad_sec</property> </product>
        <product> <value> 0.10 </value> <property>fcs/elevator-pos-rad</property> </product>
      </sum>
    </function>

    <axis name="LIFT">
      <function name="aero/force/lift">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>aero/function/cl-total</property>
        </product>
      </function>
    </axis>

    <axis name="DRAG">
      <!-- CD = CD0 + K CL^2 with CD0 0.04 and K = 1/(pi e AR) = 0.036 (e 0.8); the control
           drag terms and the post-stall rise as the Ultra Stick's. Cruise drag at 20 m/s:
           about 12.3 N. -->
      <function name="aero/force/drag">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <sum>
            <value> 0.04 </value>
            <product> <value> 0.036 </value> <property>aero/function/cl-total</property> <property>aero/function/cl-total</property> </product>
            <abs> <product> <value> 0.0135 </value> <property>fcs/elevator-pos-rad</property> </product> </abs>
            <abs> <product> <value> 0.0302 </value> <property>fcs/aileron-pos-rad</property> </product> </abs>
            <abs> <product> <value> 0.0303 </value> <property>fcs/rudder-pos-rad</property> </product> </abs>
            <table>
              <independentVar lookup="row">aero/alpha-rad</independentVar>
              <tableData>
                -1.57  1.20
                -0.60  0.50
                -0.35  0.10
                -0.25  0.00
                 0.25  0.00
                 0.35  0.10
                 0.60  0.50
                 1.57  1.20
              </tableData>
            </table>
          </sum>
        </product>
      </function>
    </axis>

    <axis name="SIDE">
      <!-- CYbeta -0.6 (range -0.5..-1.0), CYp -0.0375 and CYr 0.15 (Ultra Stick), CYdr 0.19. -->
      <function name="aero/force/side">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <sum>
            <product> <value> -0.6 </value> <property>aero/beta-rad</property> </product>
            <product> <value> -0.0375 </value> <property>aero/bi2vel</property> <property>velocities/p-aero-rad_sec</property> </product>
            <product> <value> 0.15 </value> <property>aero/bi2vel</property> <property>velocities/r-aero-rad_sec</property> </product>
            <product> <value> 0.19 </value> <property>fcs/rudder-pos-rad</property> </product>
          </sum>
        </product>
      </function>
    </axis>

    <axis name="ROLL">
      <!-- Clbeta -0.08 (range -0.05..-0.13), Clp -0.55, Clr 0.15 (range 0.11..0.25),
           Clda 0.16 (range 0.15..0.17, JSBSim sign), Cldr 0.01 (as the Ultra Stick's 0.0115). -->
      <function name="aero/moment/roll">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <sum>
            <product> <value> -0.08 </value> <property>aero/beta-rad</property> </product>
            <product> <value> -0.55 </value> <property>aero/bi2vel</property> <property>velocities/p-aero-rad_sec</property> </product>
            <product> <value> 0.15 </value> <property>aero/bi2vel</property> <property>velocities/r-aero-rad_sec</property> </product>
            <product> <value> 0.16 </value> <property>fcs/aileron-pos-rad</property> </product>
            <product> <value> 0.01 </value> <property>fcs/rudder-pos-rad</property> </product>
          </sum>
        </product>
      </function>
    </axis>

    <axis name="PITCH">
      <!-- Cm0 -0.02 (gives a small nose-up trim elevator), Cmalpha -0.7 (static margin
           about 0.125), Cmq -13.6, Cmde -0.9. -->
      <function name="aero/moment/pitch">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <sum>
            <value> -0.02 </value>
            <product> <value> -0.7 </value> <property>aero/alpha-rad</property> </product>
            <product> <value> -13.6 </value> <property>aero/ci2vel</property> <property>velocities/q-aero-rad_sec</property> </product>
            <product> <value> -0.9 </value> <property>fcs/elevator-pos-rad</property> </product>
          </sum>
        </product>
      </function>
    </axis>

    <axis name="YAW">
      <!-- Cnbeta 0.07, Cnp -0.05 (about -CL/8, the usual strip-theory estimate; the Ultra
           Stick's published +0.118 is not carried over), Cnr -0.14 (range -0.10..-0.18),
           Cnda -0.02 (adverse yaw, JSBSim sign; assumed), Cndr -0.10 (range -0.07..-0.18).
           Clbeta Cnr - Cnbeta Clr = +0.0007 > 0: a (weakly) stable spiral. -->
      <function name="aero/moment/yaw">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <sum>
            <product> <value> 0.07 </value> <property>aero/beta-rad</property> </product>
            <product> <value> -0.05 </value> <property>aero/bi2vel</property> <property>velocities/p-aero-rad_sec</property> </product>
            <product> <value> -0.14 </value> <property>aero/bi2vel</property> <property>velocities/r-aero-rad_sec</property> </product>
            <product> <value> -0.02 </value> <property>fcs/aileron-pos-rad</property> </product>
            <product> <value> -0.1 </value> <property>fcs/rudder-pos-rad</property> </product>
          </sum>
        </product>
      </function>
    </axis>
  </aerodynamics>
</fdm_config>
