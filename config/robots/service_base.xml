<!-- A service-robot-class differential-drive base (about 79 kg rolling mass): a 72 kg body,
     two 2 kg wheels of radius 0.085 m on a 0.5 m track with 4 cm wide tyres (a cylinder
     touches the floor at both tyre edges, so the tyres scrub in turns), and two ball casters,
     front and rear. Its drives give about 6 N m (torque_limit in service_base.yaml).
     Frames follow REP-103 (x forward, y left, z up); the base frame is the axle centre.
     Wheel joints follow the package's convention: `left_wheel_joint` is the paper's left wheel,
     whose torque turns the robot toward +omega, which in REP-103 is the wheel at y = -R. -->
<mujoco model="service_base">
  <compiler angle="radian"/>
  <option timestep="0.001" integrator="implicitfast"/>
  <default>
    <geom contype="1" conaffinity="1" condim="3"/>
    <default class="wheel">
      <geom type="cylinder" size="0.085 0.02" friction="0.9 0.005 0.0001" mass="2.0"
            euler="1.5707963267948966 0 0"/>
      <joint type="hinge" axis="0 1 0" damping="0.01"/>
    </default>
    <default class="caster">
      <geom type="sphere" size="0.04" mass="0.5" friction="0.9 0.005 0.0001"/>
      <joint type="ball" damping="0.001"/>
    </default>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 0.05" friction="0.9 0.005 0.0001"/>
    <light pos="0 0 5" dir="0 0 -1"/>
    <body name="base_link" pos="0 0 0.085">
      <freejoint name="base_free"/>
      <geom name="chassis" type="box" size="0.3 0.22 0.15" pos="-0.02 0 0.17" mass="72"
            contype="0" conaffinity="0"/>
      <body name="left_wheel" pos="0 -0.25 0">
        <joint name="left_wheel_joint" class="wheel"/>
        <geom name="left_tyre" class="wheel"/>
      </body>
      <body name="right_wheel" pos="0 0.25 0">
        <joint name="right_wheel_joint" class="wheel"/>
        <geom name="right_tyre" class="wheel"/>
      </body>
      <body name="front_caster" pos="0.25 0 -0.045">
        <joint name="front_caster_joint" class="caster"/>
        <geom name="front_caster_ball" class="caster"/>
      </body>
      <body name="rear_caster" pos="-0.25 0 -0.045">
        <joint name="rear_caster_joint" class="caster"/>
        <geom name="rear_caster_ball" class="caster"/>
      </body>
    </body>
  </worldbody>
</mujoco>
