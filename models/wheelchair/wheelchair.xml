<!--
  A typical rear-wheel-drive power wheelchair with a seated occupant (robot only, no floor).
  Dimensions, masses and their sources: README.md. Minimum MuJoCo version: 3.2 (tested on 4.0.1).

  Frames: the root body `base` sits at the drive-axle midpoint, 0.17 m above the floor,
  x forward, y left, z up. Geom groups: 2 = chair visuals, 3 = chair collision; wcnav casts
  sonar rays against group 0 only (obstacles), so the chair never sees itself.
  contype=2 / conaffinity=1: the chair collides with the world but never with itself.
-->
<mujoco model="wheelchair">
  <compiler angle="radian" autolimits="true"/>
  <option integrator="implicitfast" timestep="0.002"/>

  <default>
    <default class="wheelchair">
      <geom contype="2" conaffinity="1" group="3" density="0"/>
      <site group="4"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" density="0" rgba="0.25 0.27 0.3 1"/>
        <default class="occupant">
          <geom rgba="0.45 0.55 0.75 1"/>
        </default>
      </default>
      <default class="bumper">
        <geom type="box" rgba="1 0.5 0 0.15"/>
      </default>
      <default class="drive_wheel">
        <!-- pneumatic rubber tyre: sliding, torsional (m) and rolling (m) friction -->
        <geom type="cylinder" size="0.17 0.03" euler="1.5707963 0 0" condim="6"
              friction="0.9 0.02 0.002" mass="4.5" rgba="0.08 0.08 0.08 1"/>
        <joint type="hinge" axis="0 1 0" armature="0.1" damping="0.05"/>
      </default>
      <default class="caster">
        <!-- vertical swivel: damped bearing -->
        <joint type="hinge" axis="0 0 1" damping="0.3" frictionloss="0.02" armature="0.002"/>
        <geom type="box" size="0.015 0.03 0.05" mass="0.6" contype="0" conaffinity="0" group="2"
              rgba="0.5 0.5 0.5 1"/>
        <default class="caster_wheel">
          <geom type="cylinder" size="0.10 0.02" euler="1.5707963 0 0" condim="6"
                friction="0.8 0.01 0.001" mass="0.9" contype="2" conaffinity="1" group="3"
                rgba="0.15 0.15 0.15 1"/>
          <joint type="hinge" axis="0 1 0" damping="0.005" armature="0.001"/>
        </default>
      </default>
      <default class="anti_tip">
        <geom type="cylinder" size="0.04 0.015" euler="1.5707963 0 0" condim="3"
              friction="0.8 0.01 0.001" mass="0.5" rgba="0.6 0.1 0.1 1"/>
        <joint type="hinge" axis="0 1 0" damping="0.002" armature="0.0005"/>
      </default>
      <default class="sonar">
        <site type="sphere" size="0.012" rgba="0.1 0.8 0.1 1"/>
      </default>
    </default>
    <default class="motor">
      <!-- speed-controlled wheel motor: 100 N m/(rad/s) loop gain, 30 N m torque limit at the wheel -->
      <velocity kv="100" ctrlrange="-6 6" forcerange="-30 30"/>
    </default>
  </default>

  <worldbody>
    <body name="base" pos="0 0 0.17" childclass="wheelchair">
      <freejoint name="root"/>
      <site name="axle" pos="0 0 0" size="0.02"/>
      <!-- collision envelope: the scenario footprint (-0.30..0.75, -0.33..0.33), 0.12..0.65 m high -->
      <geom name="bumper" class="bumper" pos="0.225 0 0.215" size="0.525 0.33 0.265"/>
      <!-- heavy parts (masses: README.md), low batteries between the wheels and the casters -->
      <geom name="batteries" class="visual" type="box" pos="0.15 0 0.03" size="0.17 0.14 0.09" mass="32"/>
      <geom name="left_motor" class="visual" type="cylinder" pos="0 0.17 0" size="0.05 0.07"
            euler="1.5707963 0 0" mass="7"/>
      <geom name="right_motor" class="visual" type="cylinder" pos="0 -0.17 0" size="0.05 0.07"
            euler="1.5707963 0 0" mass="7"/>
      <geom name="chassis" class="visual" type="box" pos="0.15 0 0.13" size="0.40 0.22 0.04" mass="25"/>
      <geom name="seat" class="visual" type="box" pos="0.10 0 0.31" size="0.22 0.23 0.04" mass="8"
            rgba="0.1 0.1 0.12 1"/>
      <geom name="backrest" class="visual" type="box" pos="-0.15 0 0.63" size="0.03 0.22 0.25" mass="5"
            rgba="0.1 0.1 0.12 1"/>
      <geom name="footrest" class="visual" type="box" pos="0.65 0 -0.05" size="0.08 0.20 0.015" mass="3"/>

      <body name="occupant" pos="0.05 0 0.53">
        <!-- 80 kg seated adult, CoM 0.70 m above the floor, 0.05 m ahead of the axle -->
        <inertial pos="0 0 0" mass="80" diaginertia="4.8 5.1 2.4"/>
        <geom name="torso" class="occupant" type="capsule" fromto="-0.08 0 -0.12 -0.06 0 0.35" size="0.16"/>
        <geom name="head" class="occupant" type="sphere" pos="-0.05 0 0.55" size="0.11"/>
        <geom name="thighs" class="occupant" type="box" pos="0.17 0 -0.14" size="0.22 0.19 0.07"/>
        <geom name="shins" class="occupant" type="box" pos="0.42 0 -0.40" size="0.06 0.17 0.22"/>
      </body>

      <body name="left_wheel" pos="0 0.28 0">
        <joint name="left_wheel" class="drive_wheel"/>
        <geom name="left_wheel" class="drive_wheel"/>
      </body>
      <body name="right_wheel" pos="0 -0.28 0">
        <joint name="right_wheel" class="drive_wheel"/>
        <geom name="right_wheel" class="drive_wheel"/>
      </body>

      <!-- swivel casters: axis 0.50 m ahead of the axle, 0.05 m trail, 0.10 m wheels -->
      <body name="left_caster" pos="0.50 0.22 0.03" childclass="caster">
        <joint name="left_caster_swivel"/>
        <geom name="left_fork" pos="-0.025 0 -0.04"/>
        <body name="left_caster_wheel" pos="-0.05 0 -0.10" childclass="caster_wheel">
          <joint name="left_caster_wheel"/>
          <geom name="left_caster_wheel"/>
        </body>
      </body>
      <body name="right_caster" pos="0.50 -0.22 0.03" childclass="caster">
        <joint name="right_caster_swivel"/>
        <geom name="right_fork" pos="-0.025 0 -0.04"/>
        <body name="right_caster_wheel" pos="-0.05 0 -0.10" childclass="caster_wheel">
          <joint name="right_caster_wheel"/>
          <geom name="right_caster_wheel"/>
        </body>
      </body>

      <!-- anti-tip wheels: 0.25 m behind the axle, 0.03 m above the floor -->
      <body name="left_anti_tip" pos="-0.25 0.18 -0.10" childclass="anti_tip">
        <joint name="left_anti_tip"/>
        <geom name="left_anti_tip"/>
      </body>
      <body name="right_anti_tip" pos="-0.25 -0.18 -0.10" childclass="anti_tip">
        <joint name="right_anti_tip"/>
        <geom name="right_anti_tip"/>
      </body>

      <!-- ultrasonic sensors D_S1..D_S4 (config._paper_layout), 0.35 m above the floor: sensor i
           is a cone of 7 rays over +-22.5 deg, sites sonar<i>_<k>, each ray along its site's +z axis.
           wcnav.world.arena rebuilds these from the scenario's sensor layout. -->
      <site name="sonar0_0" class="sonar" pos="0.6574 0.2772 0.18" zaxis="0.707107604 0.707105959 0"/>
      <site name="sonar0_1" class="sonar" pos="0.6574 0.2772 0.18" zaxis="0.608762109 0.793352818 0"/>
      <site name="sonar0_2" class="sonar" pos="0.6574 0.2772 0.18" zaxis="0.500000477 0.866025128 0"/>
      <site name="sonar0_3" class="sonar" pos="0.6574 0.2772 0.18" zaxis="0.382683659 0.923879439 0"/>
      <site name="sonar0_4" class="sonar" pos="0.6574 0.2772 0.18" zaxis="0.258818986 0.965925842 0"/>
      <site name="sonar0_5" class="sonar" pos="0.6574 0.2772 0.18" zaxis="0.130525828 0.991444909 0"/>
      <site name="sonar0_6" class="sonar" pos="0.6574 0.2772 0.18" zaxis="-0.000000673 1.000000000 0"/>
      <site name="sonar1_0" class="sonar" pos="0.7386 0.1148 0.18" zaxis="1.000000000 -0.000001000 0"/>
      <site name="sonar1_1" class="sonar" pos="0.7386 0.1148 0.18" zaxis="0.991444952 0.130525504 0"/>
      <site name="sonar1_2" class="sonar" pos="0.7386 0.1148 0.18" zaxis="0.965925927 0.258818671 0"/>
      <site name="sonar1_3" class="sonar" pos="0.7386 0.1148 0.18" zaxis="0.923879564 0.382683357 0"/>
      <site name="sonar1_4" class="sonar" pos="0.7386 0.1148 0.18" zaxis="0.866025292 0.500000194 0"/>
      <site name="sonar1_5" class="sonar" pos="0.7386 0.1148 0.18" zaxis="0.793353017 0.608761850 0"/>
      <site name="sonar1_6" class="sonar" pos="0.7386 0.1148 0.18" zaxis="0.707106190 0.707107373 0"/>
      <site name="sonar2_0" class="sonar" pos="0.7386 -0.1148 0.18" zaxis="0.707106190 -0.707107373 0"/>
      <site name="sonar2_1" class="sonar" pos="0.7386 -0.1148 0.18" zaxis="0.793353017 -0.608761850 0"/>
      <site name="sonar2_2" class="sonar" pos="0.7386 -0.1148 0.18" zaxis="0.866025292 -0.500000194 0"/>
      <site name="sonar2_3" class="sonar" pos="0.7386 -0.1148 0.18" zaxis="0.923879564 -0.382683357 0"/>
      <site name="sonar2_4" class="sonar" pos="0.7386 -0.1148 0.18" zaxis="0.965925927 -0.258818671 0"/>
      <site name="sonar2_5" class="sonar" pos="0.7386 -0.1148 0.18" zaxis="0.991444952 -0.130525504 0"/>
      <site name="sonar2_6" class="sonar" pos="0.7386 -0.1148 0.18" zaxis="1.000000000 0.000001000 0"/>
      <site name="sonar3_0" class="sonar" pos="0.6574 -0.2772 0.18" zaxis="-0.000000673 -1.000000000 0"/>
      <site name="sonar3_1" class="sonar" pos="0.6574 -0.2772 0.18" zaxis="0.130525828 -0.991444909 0"/>
      <site name="sonar3_2" class="sonar" pos="0.6574 -0.2772 0.18" zaxis="0.258818986 -0.965925842 0"/>
      <site name="sonar3_3" class="sonar" pos="0.6574 -0.2772 0.18" zaxis="0.382683659 -0.923879439 0"/>
      <site name="sonar3_4" class="sonar" pos="0.6574 -0.2772 0.18" zaxis="0.500000477 -0.866025128 0"/>
      <site name="sonar3_5" class="sonar" pos="0.6574 -0.2772 0.18" zaxis="0.608762109 -0.793352818 0"/>
      <site name="sonar3_6" class="sonar" pos="0.6574 -0.2772 0.18" zaxis="0.707107604 -0.707105959 0"/>
    </body>
  </worldbody>

  <actuator>
    <velocity name="left_motor" class="motor" joint="left_wheel"/>
    <velocity name="right_motor" class="motor" joint="right_wheel"/>
  </actuator>

  <sensor>
    <!-- wheel encoders (quantized to ticks in Python) and rim speeds -->
    <jointpos name="left_wheel_angle" joint="left_wheel"/>
    <jointpos name="right_wheel_angle" joint="right_wheel"/>
    <jointvel name="left_wheel_speed" joint="left_wheel"/>
    <jointvel name="right_wheel_speed" joint="right_wheel"/>
    <!-- world-frame velocities of the wheel centres (ground speed of the contact points) -->
    <framelinvel name="left_hub_vel" objtype="xbody" objname="left_wheel"/>
    <framelinvel name="right_hub_vel" objtype="xbody" objname="right_wheel"/>
    <!-- chair velocity at the axle midpoint, world frame -->
    <framelinvel name="axle_vel" objtype="site" objname="axle"/>
    <frameangvel name="axle_angvel" objtype="site" objname="axle"/>
  </sensor>
</mujoco>
