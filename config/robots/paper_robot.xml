<!-- The paper's robot (Tang et al. 2024) with real wheels: rolling mass 4 kg, yaw inertia
     2.5 kg m^2 about the axle centre, wheel radius r 0.1 m, half track R 0.4 m (the figures
     `wmr-robot describe` computes from this file; the base's inertia is chosen so that they
     come out so). Two casters, front and rear, keep the light body level under the wheel torques
     (one caster would let the drives' reaction pitch the 4 kg body over the axle); each is a
     ball on a ball joint, which rolls in any direction. Tyre and floor friction 4: the paper's
     disturbance asks each wheel for up to ~50 N of traction on ~18 N of load.
     Tyres crowned: the tread is rounded across (an ellipsoid 1 cm in half-width), so each
     touches the floor at one point under its centre, as the paper's wheels do; a flat tread
     (a cylinder) touches at both edges and scrubs in turns, a yaw friction the paper's model
     does not have. Contacts: elliptic friction cones, so a contact's normal stiffness does not depend on its
     friction (with MuJoCo's default pyramidal cones it falls with mu^2, and the four supports
     in a line, wheels and casters, share the weight by stiffness: casters of friction 0.5
     took 31 of the 37 N and left the tyres without grip). The floor's solref is the tyres'
     (MuJoCo averages the two): a rolling contact's lateral creep in a turn is about
     timeconst / 2 x v omega (friction rows have damping, no stiffness): 5.2e-3 s x v omega at
     the averaged 0.011 s, 0.9e-3 s at 0.002 s (the least MuJoCo allows at the 1 ms timestep).
     Frames follow REP-103 (x forward, y left, z up); the base frame is the axle centre.
     Wheel joints follow the package's convention: `left_wheel_joint` is the paper's left wheel,
     whose torque turns the robot toward +omega, which in REP-103 is the wheel at y = -R. -->
<mujoco model="paper_robot">
  <compiler angle="radian"/>
  <option timestep="0.001" integrator="implicitfast" noslip_iterations="5" cone="elliptic"/>
  <default>
    <geom contype="1" conaffinity="1" condim="3"/>
    <default class="wheel">
      <geom type="ellipsoid" size="0.1 0.1 0.01" friction="4 0.005 0.0001"
            solref="0.002 1" euler="1.5707963267948966 0 0"/>
      <joint type="hinge" axis="0 1 0" damping="0"/>
    </default>
    <default class="caster">
      <geom type="sphere" size="0.03" mass="0.025" friction="1 0.005 0.0001"/>
      <joint type="ball" damping="0.0001"/>
    </default>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 0.05" friction="4 0.005 0.0001" solref="0.002 1"/>
    <light pos="0 0 5" dir="0 0 -1"/>
    <body name="base_link" pos="0 0 0.1">
      <freejoint name="base_free"/>
      <!-- Chassis: mass and inertia chosen for the paper's m and J (rolling, about the axle). -->
      <inertial pos="0 0 0.02" mass="3.35" diaginertia="1.0 1.4 2.3984686667"/>
      <geom name="chassis" type="box" size="0.3 0.35 0.02" pos="0 0 0.02" contype="0"
            conaffinity="0" mass="0"/>
      <body name="left_wheel" pos="0 -0.4 0">
        <!-- A wheel of 0.2 kg, r 0.1 m, 2 cm wide (a solid disc's inertia). -->
        <inertial pos="0 0 0" mass="0.2" diaginertia="0.00050666667 0.001 0.00050666667"/>
        <joint name="left_wheel_joint" class="wheel"/>
        <geom name="left_tyre" class="wheel"/>
      </body>
      <body name="right_wheel" pos="0 0.4 0">
        <!-- A wheel of 0.2 kg, r 0.1 m, 2 cm wide (a solid disc's inertia). -->
        <inertial pos="0 0 0" mass="0.2" diaginertia="0.00050666667 0.001 0.00050666667"/>
        <joint name="right_wheel_joint" class="wheel"/>
        <geom name="right_tyre" class="wheel"/>
      </body>
      <body name="front_caster" pos="0.3 0 -0.07">
        <joint name="front_caster_joint" class="caster"/>
        <geom name="front_caster_ball" class="caster"/>
      </body>
      <body name="rear_caster" pos="-0.3 0 -0.07">
        <joint name="rear_caster_joint" class="caster"/>
        <geom name="rear_caster_ball" class="caster"/>
      </body>
    </body>
  </worldbody>
</mujoco>
