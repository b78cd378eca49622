<!--
  Quadruped for srb_jump_planner: a Mini-Cheetah-class robot of 9.0 kg built for pronking jumps
  (all four feet together) planned with a single rigid body. Mass, composite inertia and gravity
  of the plan are computed from this file (robot.yaml next to it names the feet and the reach).
  - Trunk: box 0.38 x 0.20 x 0.10 m of 7.0 kg (uniform-box inertia), its CoM 8 mm ahead of the
    box centre so that the whole-body CoM lies over the middle of the feet at stand (the knees
    point back and pull the leg masses behind the hips). Most of the mass sits in the trunk so
    that the legs are light and the single-rigid-body plan fits.
  - Legs (front_left, front_right, rear_left, rear_right), 0.5 kg each: abad link 0.2 kg (the
    hip motors), thigh 0.2 kg (knee motor near the hip), shank 0.08 kg, foot 0.02 kg. Abad axes
    (about x) at x = +-0.19, y = +-0.05 on the trunk's mid-plane; the leg plane 0.06 m outside,
    so the feet stand at y = +-0.11. Hip and knee about y; thigh and shank 0.20 m each.
  - Knees bend backwards on all four legs (knee behind the foot, knee angle negative); the knee
    stops at -0.35 rad short of straight, off the singularity (longest leg 0.394 m).
  - Motors: abad and hip 17 N m, knee 25 N m. A leg holds 165 N vertically at the stand posture
    and at least 121 N anywhere in the reach boxes; planned pronks of 0.20 m up and 0.40 m forward
    ask at most about 40 % of a motor's limit. Joint damping 0.05 N m s/rad, armature (reflected
    rotor inertia) 0.0022 kg m^2 for abad/hip (6:1 gearing) and 0.005 kg m^2 for the knee (9:1).
  - Feet: a 0.02 m collision sphere on each foot body is the only leg geom that touches the
    floor; the trunk box `base` collides with the floor too (falls). Friction 0.8, condim 3.
  - Keyframe `stand`: level trunk, feet under the hips, whole-body CoM 0.27 m above the floor
    (the default stand height, initial guess of the stand-posture IK).
-->
<mujoco model="quadruped">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81"/>

  <default>
    <joint type="hinge" damping="0.05" armature="0.0022"/>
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
    <body name="base" pos="0 0 0.28163">
      <freejoint name="root"/>
      <inertial pos="0.008 0 0" mass="7.0" diaginertia="0.0292 0.0901 0.1076"/>
      <geom name="base" type="box" size="0.19 0.10 0.05" contype="2" conaffinity="1"
            rgba="0.2 0.45 0.8 1"/>
      <site name="imu" pos="0 0 0" size="0.01"/>

      <body name="front_left_abad_link" pos="0.19 0.05 0">
        <joint name="front_left_abad" axis="1 0 0" range="-0.8 0.8"/>
        <inertial pos="0 0.03 0" mass="0.2" diaginertia="0.00012 0.00015 0.00012"/>
        <geom type="cylinder" size="0.035 0.025" pos="0 0.03 0" euler="1.5708 0 0"/>
        <body name="front_left_thigh" pos="0 0.06 0">
          <joint name="front_left_hip" axis="0 1 0" range="-1.2 2.8"/>
          <inertial pos="0 0 -0.04" mass="0.2" diaginertia="0.0006 0.0006 0.00008"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.016"/>
          <body name="front_left_shank" pos="0 0 -0.2">
            <joint name="front_left_knee" axis="0 1 0" range="-2.6 -0.35" armature="0.005"/>
            <inertial pos="0 0 -0.1" mass="0.08" diaginertia="0.00027 0.00027 0.00001"/>
            <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.011" rgba="0.85 0.45 0.15 1"/>
            <body name="front_left_foot" pos="0 0 -0.2">
              <inertial pos="0 0 0" mass="0.02" diaginertia="3e-6 3e-6 3e-6"/>
              <geom name="front_left_foot" type="sphere" size="0.02" contype="2" conaffinity="1"
                    friction="0.8 0.005 0.0001" condim="3" rgba="0.15 0.15 0.15 1"/>
            </body>
          </body>
        </body>
      </body>

      <body name="front_right_abad_link" pos="0.19 -0.05 0">
        <joint name="front_right_abad" axis="1 0 0" range="-0.8 0.8"/>
        <inertial pos="0 -0.03 0" mass="0.2" diaginertia="0.00012 0.00015 0.00012"/>
        <geom type="cylinder" size="0.035 0.025" pos="0 -0.03 0" euler="1.5708 0 0"/>
        <body name="front_right_thigh" pos="0 -0.06 0">
          <joint name="front_right_hip" axis="0 1 0" range="-1.2 2.8"/>
          <inertial pos="0 0 -0.04" mass="0.2" diaginertia="0.0006 0.0006 0.00008"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.016"/>
          <body name="front_right_shank" pos="0 0 -0.2">
            <joint name="front_right_knee" axis="0 1 0" range="-2.6 -0.35" armature="0.005"/>
            <inertial pos="0 0 -0.1" mass="0.08" diaginertia="0.00027 0.00027 0.00001"/>
            <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.011" rgba="0.85 0.45 0.15 1"/>
            <body name="front_right_foot" pos="0 0 -0.2">
              <inertial pos="0 0 0" mass="0.02" diaginertia="3e-6 3e-6 3e-6"/>
              <geom name="front_right_foot" type="sphere" size="0.02" contype="2" conaffinity="1"
                    friction="0.8 0.005 0.0001" condim="3" rgba="0.15 0.15 0.15 1"/>
            </body>
          </body>
        </body>
      </body>

      <body name="rear_left_abad_link" pos="-0.19 0.05 0">
        <joint name="rear_left_abad" axis="1 0 0" range="-0.8 0.8"/>
        <inertial pos="0 0.03 0" mass="0.2" diaginertia="0.00012 0.00015 0.00012"/>
        <geom type="cylinder" size="0.035 0.025" pos="0 0.03 0" euler="1.5708 0 0"/>
        <body name="rear_left_thigh" pos="0 0.06 0">
          <joint name="rear_left_hip" axis="0 1 0" range="-1.2 2.8"/>
          <inertial pos="0 0 -0.04" mass="0.2" diaginertia="0.0006 0.0006 0.00008"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.016"/>
          <body name="rear_left_shank" pos="0 0 -0.2">
            <joint name="rear_left_knee" axis="0 1 0" range="-2.6 -0.35" armature="0.005"/>
            <inertial pos="0 0 -0.1" mass="0.08" diaginertia="0.00027 0.00027 0.00001"/>
            <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.011" rgba="0.85 0.45 0.15 1"/>
            <body name="rear_left_foot" pos="0 0 -0.2">
              <inertial pos="0 0 0" mass="0.02" diaginertia="3e-6 3e-6 3e-6"/>
              <geom name="rear_left_foot" type="sphere" size="0.02" contype="2" conaffinity="1"
                    friction="0.8 0.005 0.0001" condim="3" rgba="0.15 0.15 0.15 1"/>
            </body>
          </body>
        </body>
      </body>

      <body name="rear_right_abad_link" pos="-0.19 -0.05 0">
        <joint name="rear_right_abad" axis="1 0 0" range="-0.8 0.8"/>
        <inertial pos="0 -0.03 0" mass="0.2" diaginertia="0.00012 0.00015 0.00012"/>
        <geom type="cylinder" size="0.035 0.025" pos="0 -0.03 0" euler="1.5708 0 0"/>
        <body name="rear_right_thigh" pos="0 -0.06 0">
          <joint name="rear_right_hip" axis="0 1 0" range="-1.2 2.8"/>
          <inertial pos="0 0 -0.04" mass="0.2" diaginertia="0.0006 0.0006 0.00008"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.016"/>
          <body name="rear_right_shank" pos="0 0 -0.2">
            <joint name="rear_right_knee" axis="0 1 0" range="-2.6 -0.35" armature="0.005"/>
            <inertial pos="0 0 -0.1" mass="0.08" diaginertia="0.00027 0.00027 0.00001"/>
            <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.011" rgba="0.85 0.45 0.15 1"/>
            <body name="rear_right_foot" pos="0 0 -0.2">
              <inertial pos="0 0 0" mass="0.02" diaginertia="3e-6 3e-6 3e-6"/>
              <geom name="rear_right_foot" type="sphere" size="0.02" contype="2" conaffinity="1"
                    friction="0.8 0.005 0.0001" condim="3" rgba="0.15 0.15 0.15 1"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="front_left_abad" joint="front_left_abad" ctrlrange="-17 17"/>
    <motor name="front_left_hip" joint="front_left_hip" ctrlrange="-17 17"/>
    <motor name="front_left_knee" joint="front_left_knee" ctrlrange="-25 25"/>
    <motor name="front_right_abad" joint="front_right_abad" ctrlrange="-17 17"/>
    <motor name="front_right_hip" joint="front_right_hip" ctrlrange="-17 17"/>
    <motor name="front_right_knee" joint="front_right_knee" ctrlrange="-25 25"/>
    <motor name="rear_left_abad" joint="rear_left_abad" ctrlrange="-17 17"/>
    <motor name="rear_left_hip" joint="rear_left_hip" ctrlrange="-17 17"/>
    <motor name="rear_left_knee" joint="rear_left_knee" ctrlrange="-25 25"/>
    <motor name="rear_right_abad" joint="rear_right_abad" ctrlrange="-17 17"/>
    <motor name="rear_right_hip" joint="rear_right_hip" ctrlrange="-17 17"/>
    <motor name="rear_right_knee" joint="rear_right_knee" ctrlrange="-25 25"/>
  </actuator>

  <keyframe>
    <key name="stand" qpos="0 0 0.28163 1 0 0 0  0 0.85784 -1.71569  0 0.85784 -1.71569  0 0.85784 -1.71569  0 0.85784 -1.71569"/>
  </keyframe>
</mujoco>
