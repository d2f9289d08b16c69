<!--
  Unitree A1 for modskill, written from ../shared/a1-spec.md (the Menagerie / Unitree URDF figures):
  primitive collision geometry, no meshes.
  - Torque motors (gear 1): modskill runs its own PD controller (Kp 20, Kd 0.5) and the DC motor model
    of [env.motor] (torque falling with joint speed to zero at 21 rad/s, at most 33.5 N m) in Rust.
  - No passive joint damping or frictionloss, as Isaac Lab's A1 (friction 0; the PD's Kd is the only
    damping); [env.motor] joint_damping / joint_frictionloss write other values; armature 0.01.
  - Pyramidal friction cone, condim 3 everywhere (an elliptic cone costs ~4x per step here).
  - Robot geoms have contype 0 / conaffinity 1 and the floor contype 1 / conaffinity 0, so the robot
    collides with the floor only: no leg-leg or leg-trunk self-collision.
  - Visual only (no effect on the physics): a floor of 0.5 m checker squares, so that motion is
    visible in `modskill render`, a sky, and an offscreen buffer large enough for its frames.
  - Feet are the sphere geoms of the calf bodies; the env counts every other trunk/thigh/calf geom
    touching the floor as a collision, and a trunk contact ends the episode.
-->
<mujoco model="unitree_a1">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" cone="pyramidal" integrator="Euler"/>

  <visual>
    <global offwidth="1280" offheight="960"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5"/>
  </visual>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.7 0.85" rgb2="0.95 0.95 0.95" width="64" height="384"/>
    <texture name="checker" type="2d" builtin="checker" rgb1="0.82 0.8 0.74" rgb2="0.62 0.6 0.56" width="64" height="64"/>
    <material name="floor" texture="checker" texrepeat="1 1" texuniform="true"/>
  </asset>

  <default>
    <joint armature="0.01" damping="0" frictionloss="0"/>
    <motor ctrlrange="-33.5 33.5"/>
    <default class="abduction">
      <joint axis="1 0 0" range="-0.802851 0.802851"/>
    </default>
    <default class="hip">
      <joint axis="0 1 0" range="-1.0472 4.18879"/>
    </default>
    <default class="knee">
      <joint axis="0 1 0" range="-2.69653 -0.916298"/>
    </default>
    <default class="collision">
      <geom contype="0" conaffinity="1" condim="3" friction="0.8 0.02 0.01" rgba="0.35 0.35 0.4 1"/>
      <default class="foot">
        <geom type="sphere" size="0.02" friction="0.8 0.02 0.01" rgba="0.1 0.1 0.1 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" contype="1" conaffinity="0" condim="3" friction="1.0 0.005 0.0001" material="floor"/>
    <body name="trunk" pos="0 0 0.42">
      <freejoint name="root"/>
      <inertial pos="0 0.0041 -0.0005" mass="4.713" fullinertia="0.0158533 0.0377999 0.0456542 -3.66e-05 -6.11e-05 -2.75e-05"/>
      <geom name="trunk" class="collision" type="box" size="0.125 0.04 0.057"/>
      <body name="FR_hip" pos="0.183 -0.047 0">
        <inertial pos="-0.003311 -0.000635 3.1e-05" mass="0.696" diaginertia="0.000807752 0.00055293 0.000468983"/>
        <joint name="FR_hip_joint" class="abduction"/>
        <geom class="collision" type="cylinder" size="0.04 0.04" pos="0 -0.055 0" quat="0.707107 0.707107 0 0"/>
        <body name="FR_thigh" pos="0 -0.08505 0">
          <inertial pos="-0.003237 0.022327 -0.027326" mass="1.013" diaginertia="0.00555739 0.00513936 0.00133944"/>
          <joint name="FR_thigh_joint" class="hip"/>
          <geom class="collision" type="capsule" size="0.015" fromto="-0.02 0 0 -0.02 0 -0.16"/>
          <geom class="collision" type="capsule" size="0.015" fromto="-0.02 0 -0.16 0 0 -0.2"/>
          <body name="FR_calf" pos="0 0 -0.2">
            <inertial pos="0.00472659 0 -0.131975" mass="0.226" diaginertia="0.00340344 0.00339393 3.54834e-05"/>
            <joint name="FR_calf_joint" class="knee"/>
            <geom class="collision" type="capsule" size="0.01" fromto="0 0 0 0.02 0 -0.13"/>
            <geom class="collision" type="capsule" size="0.01" fromto="0.02 0 -0.13 0 0 -0.2"/>
            <geom name="FR_foot" class="foot" pos="0 0 -0.2"/>
          </body>
        </body>
      </body>
      <body name="FL_hip" pos="0.183 0.047 0">
        <inertial pos="-0.003311 0.000635 3.1e-05" mass="0.696" diaginertia="0.000807752 0.00055293 0.000468983"/>
        <joint name="FL_hip_joint" class="abduction"/>
        <geom class="collision" type="cylinder" size="0.04 0.04" pos="0 0.055 0" quat="0.707107 0.707107 0 0"/>
        <body name="FL_thigh" pos="0 0.08505 0">
          <inertial pos="-0.003237 -0.022327 -0.027326" mass="1.013" diaginertia="0.00555739 0.00513936 0.00133944"/>
          <joint name="FL_thigh_joint" class="hip"/>
          <geom class="collision" type="capsule" size="0.015" fromto="-0.02 0 0 -0.02 0 -0.16"/>
          <geom class="collision" type="capsule" size="0.015" fromto="-0.02 0 -0.16 0 0 -0.2"/>
          <body name="FL_calf" pos="0 0 -0.2">
            <inertial pos="0.00472659 0 -0.131975" mass="0.226" diaginertia="0.00340344 0.00339393 3.54834e-05"/>
            <joint name="FL_calf_joint" class="knee"/>
            <geom class="collision" type="capsule" size="0.01" fromto="0 0 0 0.02 0 -0.13"/>
            <geom class="collision" type="capsule" size="0.01" fromto="0.02 0 -0.13 0 0 -0.2"/>
            <geom name="FL_foot" class="foot" pos="0 0 -0.2"/>
          </body>
        </body>
      </body>
      <body name="RR_hip" pos="-0.183 -0.047 0">
        <inertial pos="0.003311 -0.000635 3.1e-05" mass="0.696" diaginertia="0.000807752 0.00055293 0.000468983"/>
        <joint name="RR_hip_joint" class="abduction"/>
        <geom class="collision" type="cylinder" size="0.04 0.04" pos="0 -0.055 0" quat="0.707107 0.707107 0 0"/>
        <body name="RR_thigh" pos="0 -0.08505 0">
          <inertial pos="-0.003237 0.022327 -0.027326" mass="1.013" diaginertia="0.00555739 0.00513936 0.00133944"/>
          <joint name="RR_thigh_joint" class="hip"/>
          <geom class="collision" type="capsule" size="0.015" fromto="-0.02 0 0 -0.02 0 -0.16"/>
          <geom class="collision" type="capsule" size="0.015" fromto="-0.02 0 -0.16 0 0 -0.2"/>
          <body name="RR_calf" pos="0 0 -0.2">
            <inertial pos="0.00472659 0 -0.131975" mass="0.226" diaginertia="0.00340344 0.00339393 3.54834e-05"/>
            <joint name="RR_calf_joint" class="knee"/>
            <geom class="collision" type="capsule" size="0.01" fromto="0 0 0 0.02 0 -0.13"/>
            <geom class="collision" type="capsule" size="0.01" fromto="0.02 0 -0.13 0 0 -0.2"/>
            <geom name="RR_foot" class="foot" pos="0 0 -0.2"/>
          </body>
        </body>
      </body>
      <body name="RL_hip" pos="-0.183 0.047 0">
        <inertial pos="0.003311 0.000635 3.1e-05" mass="0.696" diaginertia="0.000807752 0.00055293 0.000468983"/>
        <joint name="RL_hip_joint" class="abduction"/>
        <geom class="collision" type="cylinder" size="0.04 0.04" pos="0 0.055 0" quat="0.707107 0.707107 0 0"/>
        <body name="RL_thigh" pos="0 0.08505 0">
          <inertial pos="-0.003237 -0.022327 -0.027326" mass="1.013" diaginertia="0.00555739 0.00513936 0.00133944"/>
          <joint name="RL_thigh_joint" class="hip"/>
          <geom class="collision" type="capsule" size="0.015" fromto="-0.02 0 0 -0.02 0 -0.16"/>
          <geom class="collision" type="capsule" size="0.015" fromto="-0.02 0 -0.16 0 0 -0.2"/>
          <body name="RL_calf" pos="0 0 -0.2">
            <inertial pos="0.00472659 0 -0.131975" mass="0.226" diaginertia="0.00340344 0.00339393 3.54834e-05"/>
            <joint name="RL_calf_joint" class="knee"/>
            <geom class="collision" type="capsule" size="0.01" fromto="0 0 0 0.02 0 -0.13"/>
            <geom class="collision" type="capsule" size="0.01" fromto="0.02 0 -0.13 0 0 -0.2"/>
            <geom name="RL_foot" class="foot" pos="0 0 -0.2"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="FR_hip" joint="FR_hip_joint"/>
    <motor name="FR_thigh" joint="FR_thigh_joint"/>
    <motor name="FR_calf" joint="FR_calf_joint"/>
    <motor name="FL_hip" joint="FL_hip_joint"/>
    <motor name="FL_thigh" joint="FL_thigh_joint"/>
    <motor name="FL_calf" joint="FL_calf_joint"/>
    <motor name="RR_hip" joint="RR_hip_joint"/>
    <motor name="RR_thigh" joint="RR_thigh_joint"/>
    <motor name="RR_calf" joint="RR_calf_joint"/>
    <motor name="RL_hip" joint="RL_hip_joint"/>
    <motor name="RL_thigh" joint="RL_thigh_joint"/>
    <motor name="RL_calf" joint="RL_calf_joint"/>
  </actuator>
</mujoco>
