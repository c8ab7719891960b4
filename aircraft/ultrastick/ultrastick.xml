<?xml version="1.0"?>
<!--
  Ultra Stick 25e (the intruder), written for encsim from the University of Minnesota UAV
  Lab's flight-identified model.

  Sources (see shared docs/aircraft-data.md):
    [UMN-aero]  UASLab/OpenFlight Simulation/Config/UltraStick25e/Config_UltraStick25e_Aero.m
                (Dorobantu et al. system identification; rates normalised with b/2V, c/2V;
                forces in wind axes, moments in body axes)
    [UMN-cfg]   UASLab/OpenFlight Simulation/Libraries/UltraStick25e_config.m (mass, inertia,
                geometry, propulsion)
    [UMN-val]   UASLab/OpenFlight ValidatedDynamics.txt (trim and modes at 17 m/s, used to
                validate this model in tests/test_airframe.py)
    [FASER]     NASA FASER Ultra Stick 120 tables (geometrically similar), for the stall
  Sign conventions: JSBSim's. Positive fcs/aileron-cmd-norm rolls right (UMN's aileron is
  positive trailing edge down on the right wing, which rolls left, so Clda and Cnda change
  sign here); positive elevator is trailing edge down (nose down); positive rudder is
  trailing edge left (nose left), as in UMN's data.
  Control surfaces: +-25 deg [UMN-cfg]. The 150 deg/s surface rate limit [UMN-cfg] is
  applied by encsim's autopilot (sim/autopilot.py), not here, so JSBSim's trim can move
  the surfaces freely.
-->
<fdm_config name="ultrastick" version="2.0" release="BETA"
            xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
            xsi:noNamespaceSchemaLocation="http://jsbsim.sourceforge.net/JSBSim.xsd">

  <fileheader>
    <author>encsim</author>
    <description>Ultra Stick 25e from UMN UAV Lab identified aerodynamics</description>
    <version>1.0</version>
  </fileheader>

  <metrics>
    <wingarea unit="M2"> 0.3097 </wingarea>  <!-- S [UMN-cfg] -->
    <wingspan unit="M"> 1.27 </wingspan>     <!-- b [UMN-cfg] -->
    <chord unit="M"> 0.25 </chord>           <!-- mean aerodynamic chord [UMN-cfg] -->
    <htailarea unit="M2"> 0.0 </htailarea>
    <htailarm unit="M"> 0.0 </htailarm>
    <vtailarea unit="M2"> 0.0 </vtailarea>
    <vtailarm unit="M"> 0.0 </vtailarm>
    <!-- Structural frame: x aft, y right, z up (metres). The aerodynamic reference point,
         the CG and the eye point coincide: UMN's coefficients are about the CG. -->
    <location name="AERORP" unit="M"> <x> 0.0 </x> <y> 0.0 </y> <z> 0.0 </z> </location>
    <location name="EYEPOINT" unit="M"> <x> 0.0 </x> <y> 0.0 </y> <z> 0.0 </z> </location>
    <location name="VRP" unit="M"> <x> 0.0 </x> <y> 0.0 </y> <z> 0.0 </z> </location>
  </metrics>

  <mass_balance>
    <!-- Inertia about the CG [UMN-cfg]: Ixx 0.07151, Iyy 0.08636, Izz 0.15364, Ixz 0.014
         kg m^2; JSBSim's default (negated) cross-product convention takes -0.014. -->
    <ixx unit="KG*M2"> 0.07151 </ixx>
    <iyy unit="KG*M2"> 0.08636 </iyy>
    <izz unit="KG*M2"> 0.15364 </izz>
    <ixz unit="KG*M2"> -0.014 </ixz>
    <emptywt unit="KG"> 1.959 </emptywt>  <!-- flying mass with battery [UMN-cfg] -->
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
    <!-- One E-flite Power 25 driving an APC 12x6E [UMN-cfg]; thrust along the body x axis
         through the CG (UMN models no thrust offset). -->
    <engine file="eflite_power25">
      <thruster file="apc_12x6e">
        <location unit="M"> <x> -0.45 </x> <y> 0.0 </y> <z> 0.0 </z> </location>
        <orient unit="DEG"> <pitch> 0.0 </pitch> <roll> 0.0 </roll> <yaw> 0.0 </yaw> </orient>
        <sense> 1 </sense>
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
    <!-- CL(alpha) including CL0. Linear CL0 + CLalpha alpha [UMN-aero: CL0 0.1086,
         CLalpha 4.58 /rad] up to 0.16 rad; above, rounded into CLmax 1.007 at 14.5 deg and a
         plateau near 1.0 as the Ultra Stick 120 tables show [FASER]; the post-stall fall and
         the negative-alpha stall are assumed (symmetric-ish flat plate). -->
    <function name="aero/function/cl-alpha">
      <table>
        <independentVar lookup="row">aero/alpha-rad</independentVar>
        <tableData>
          -1.5700  0.0000
          -0.5000 -0.4500
          -0.3000 -0.7000
          -0.2000 -0.7500
          -0.1500 -0.5784
           0.0000  0.1086
           0.1600  0.8414
           0.2000  0.9550
           0.2531  1.0070
           0.3000  1.0000
           0.3500  0.9800
           0.5000  0.8500
           0.8000  0.6000
           1.5700  0.0000
        </tableData>
      </table>
    </function>

    <!-- Total CL: CL(alpha) + CLq q c/2V + CLde de [UMN-aero: CLq 6.1639, CLde 0.0983] -->
    <function name="aero/function/cl-total">
      <sum>
        <property>aero/function/cl-alpha</property>
        <product> <value> 6.1639 </value> <property>aero/ci2vel</property> <property>velocities/q-aero-rad_sec</property> </product>
        <product> <value> 0.0983 </value> <property>fcs/elevator-pos-rad</property> </product>
      </sum>
    </function>

    <axis name="LIFT">
      <function name="aero/force/lift">
        <description>Lift = qbar S CL</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>aero/function/cl-total</property>
        </product>
      </function>
    </axis>

    <axis name="DRAG">
      <!-- CD = 0.0434 + 0.0815 (CL - 0.23)^2 + |0.0135 de| + |0.0302 da| + |0.0303 dr|
           [UMN-aero]; plus an assumed post-stall rise (zero below 0.25 rad). -->
      <function name="aero/force/drag">
        <description>Drag = qbar S CD</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <sum>
            <value> 0.0434 </value>
            <product>
              <value> 0.0815 </value>
              <pow>
                <difference> <property>aero/function/cl-total</property> <value> 0.23 </value> </difference>
                <value> 2.0 </value>
              </pow>
            </product>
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
      <!-- CY = CYbeta beta + CYp pb/2V + CYr rb/2V + CYdr dr
           [UMN-aero: -0.4889, -0.0375, 0.150, 0.1913] -->
      <function name="aero/force/side">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <sum>
            <product> <value> -0.4889 </value> <property>aero/beta-rad</property> </product>
            <product> <value> -0.0375 </value> <property>aero/bi2vel</property> <property>velocities/p-aero-rad_sec</property> </product>
            <product> <value> 0.150 </value> <property>aero/bi2vel</property> <property>velocities/r-aero-rad_sec</property> </product>
            <product> <value> 0.1913 </value> <property>fcs/rudder-pos-rad</property> </product>
          </sum>
        </product>
      </function>
    </axis>

    <axis name="ROLL">
      <!-- Cl = Clbeta beta + Clp pb/2V + Clr rb/2V + Clda da + Cldr dr
           [UMN-aero: -0.0545, -0.4496, 0.1086, -0.1646 (UMN sign, +0.1646 here), 0.0115] -->
      <function name="aero/moment/roll">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <sum>
            <product> <value> -0.0545 </value> <property>aero/beta-rad</property> </product>
            <product> <value> -0.4496 </value> <property>aero/bi2vel</property> <property>velocities/p-aero-rad_sec</property> </product>
            <product> <value> 0.1086 </value> <property>aero/bi2vel</property> <property>velocities/r-aero-rad_sec</property> </product>
            <product> <value> 0.1646 </value> <property>fcs/aileron-pos-rad</property> </product>
            <product> <value> 0.0115 </value> <property>fcs/rudder-pos-rad</property> </product>
          </sum>
        </product>
      </function>
    </axis>

    <axis name="PITCH">
      <!-- Cm = Cm0 + Cmalpha alpha + Cmq qc/2V + Cmde de
           [UMN-aero: -0.0278, -0.723, -13.5664, -0.8488] -->
      <function name="aero/moment/pitch">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <sum>
            <value> -0.0278 </value>
            <product> <value> -0.723 </value> <property>aero/alpha-rad</property> </product>
            <product> <value> -13.5664 </value> <property>aero/ci2vel</property> <property>velocities/q-aero-rad_sec</property> </product>
            <product> <value> -0.8488 </value> <property>fcs/elevator-pos-rad</property> </product>
          </sum>
        </product>
      </function>
    </axis>

    <axis name="YAW">
      <!-- Cn = Cnbeta beta + Cnp pb/2V + Cnr rb/2V + Cnda da + Cndr dr
           [UMN-aero: 0.0723, 0.118 (positive as published), -0.1833,
            0.0574 (UMN sign, -0.0574 here), -0.1811] -->
      <function name="aero/moment/yaw">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <sum>
            <product> <value> 0.0723 </value> <property>aero/beta-rad</property> </product>
            <product> <value> 0.118 </value> <property>aero/bi2vel</property> <property>velocities/p-aero-rad_sec</property> </product>
            <product> <value> -0.1833 </value> <property>aero/bi2vel</property> <property>velocities/r-aero-rad_sec</property> </product>
            <product> <value> -0.0574 </value> <property>fcs/aileron-pos-rad</property> </product>
            <product> <value> -0.1811 </value> <property>fcs/rudder-pos-rad</property> </product>
          </sum>
        </product>
      </function>
    </axis>
  </aerodynamics>
</fdm_config>
