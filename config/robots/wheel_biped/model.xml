<!--
  Wheel-legged biped for srb_jump_planner: a box base, per side a two-link leg in the sagittal
  plane (hip pitch, knee pitch, 0.14 m links) and a driven wheel. The planner reads its mass,
  inertia, wheel radius and torque limits from here (robot.yaml beside it): total mass 12 kg (base 10.7 kg, per leg 0.25 + 0.15 kg links
  and a 0.25 kg wheel, light so that the single-rigid-body plan fits); base inertia chosen so
  that the composite inertia about the CoM at the default stand posture (CoM 0.18 m above
  ground) equals the yaml's; wheel radius 0.06 m; wheel torque limit 5 N m, hip/knee 40 N m;
  friction 0.8; straight legs put the CoM 0.325 m above ground, a little beyond the reach
  box's 0.30 m so that the knee is off its stop and off the singularity at take-off. Wheels
  collide with the floor only (sphere collision geoms, cylinder visuals); the base collides
  with the floor (falls).
-->
<mujoco model="wheel_biped">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81"/>

  <default>
    <joint damping="0.02" armature="0.002"/>
    <geom contype="0" conaffinity="0" rgba="0.55 0.6 0.65 1"/>
    <motor ctrllimited="true"/>
  </default>

  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.25 0.28 0.32" rgb2="0.35 0.38 0.42"
             width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.1"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="grid" contype="1" conaffinity="1"
          friction="0.8 0.005 0.0001" condim="3"/>
    <body name="base" pos="0 0 0.30">
      <freejoint name="root"/>
      <inertial pos="0 0 0.005" mass="10.700" fullinertia="0.079255 0.064168 0.076173 -0.000000 -0.002837 0.000000"/>
      <geom name="base" type="box" size="0.10 0.11 0.05" pos="0 0 0.03" contype="2"
            conaffinity="1" rgba="0.2 0.45 0.8 1"/>
      <site name="imu" pos="0 0 0.03" size="0.01"/>

      <body name="left_thigh" pos="0 0.15 0">
        <joint name="left_hip" type="hinge" axis="0 1 0" range="-2.2 1.2"/>
        <inertial pos="0 0 -0.07" mass="0.25" diaginertia="0.00036 0.00036 0.00005"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.14" size="0.018"/>
        <body name="left_shin" pos="0 0 -0.14">
          <joint name="left_knee" type="hinge" axis="0 1 0" range="0.0 3.0"/>
          <inertial pos="0 0 -0.07" mass="0.15" diaginertia="0.00022 0.00022 0.00002"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.14" size="0.014"/>
          <body name="left_wheel" pos="0 0 -0.14">
            <joint name="left_wheel" type="hinge" axis="0 1 0" damping="0.005"
                   armature="0.001"/>
            <inertial pos="0 0 0" mass="0.25" diaginertia="0.00025 0.00045 0.00025"/>
            <geom name="left_wheel" type="sphere" size="0.06" contype="2" conaffinity="1"
                  friction="0.8 0.005 0.0001" condim="3" group="3"/>
            <geom name="left_wheel_visual" type="cylinder" size="0.06 0.015" euler="1.5708 0 0"
                  rgba="0.15 0.15 0.15 1"/>
            <geom type="box" size="0.04 0.017 0.006" rgba="0.9 0.7 0.1 1"/>
          </body>
        </body>
      </body>

      <body name="right_thigh" pos="0 -0.15 0">
        <joint name="right_hip" type="hinge" axis="0 1 0" range="-2.2 1.2"/>
        <inertial pos="0 0 -0.07" mass="0.25" diaginertia="0.00036 0.00036 0.00005"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.14" size="0.018"/>
        <body name="right_shin" pos="0 0 -0.14">
          <joint name="right_knee" type="hinge" axis="0 1 0" range="0.0 3.0"/>
          <inertial pos="0 0 -0.07" mass="0.15" diaginertia="0.00022 0.00022 0.00002"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.14" size="0.014"/>
          <body name="right_wheel" pos="0 0 -0.14">
            <joint name="right_wheel" type="hinge" axis="0 1 0" damping="0.005"
                   armature="0.001"/>
            <inertial pos="0 0 0" mass="0.25" diaginertia="0.00025 0.00045 0.00025"/>
            <geom name="right_wheel" type="sphere" size="0.06" contype="2" conaffinity="1"
                  friction="0.8 0.005 0.0001" condim="3" group="3"/>
            <geom name="right_wheel_visual" type="cylinder" size="0.06 0.015" euler="1.5708 0 0"
                  rgba="0.15 0.15 0.15 1"/>
            <geom type="box" size="0.04 0.017 0.006" rgba="0.9 0.7 0.1 1"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <keyframe>
    <!-- Stand posture near the default 0.18 m: the seed of the stand-posture solver. -->
    <key name="stand" qpos="0 0 0.20 1 0 0 0  -1.07 2.14 0  -1.07 2.14 0"/>
  </keyframe>

  <actuator>
    <motor name="left_hip" joint="left_hip" ctrlrange="-40 40"/>
    <motor name="left_knee" joint="left_knee" ctrlrange="-40 40"/>
    <motor name="left_wheel" joint="left_wheel" ctrlrange="-5 5"/>
    <motor name="right_hip" joint="right_hip" ctrlrange="-40 40"/>
    <motor name="right_knee" joint="right_knee" ctrlrange="-40 40"/>
    <motor name="right_wheel" joint="right_wheel" ctrlrange="-5 5"/>
  </actuator>
</mujoco>
