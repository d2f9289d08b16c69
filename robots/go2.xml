<!--
  Unitree Go2 for modskill, written from robots/go2-spec.md (Unitree's URDF figures as MuJoCo Menagerie's
  unitree_go2 carries them, Unitree's motor figures): primitive collision geometry, no meshes. The
  body, joint and foot-geom names are Menagerie's (root body `base`, feet FR, FL, RR, RL), so that
  robots/go2.toml reads Menagerie's model too (`[env] model` or `--model`).
  - Torque motors (gear 1): modskill runs its own PD controller and the DC motor model of robots/go2.toml
    (hip and thigh 23.7 N m up to 30.1 rad/s, calf 45.43 N m up to 15.7 rad/s) in Rust.
  - As the built-in A1: no passive joint damping or frictionloss (the PD's Kd is the only damping; [env.motor]
    joint_damping / joint_frictionloss write other values), armature 0.01, pyramidal cone, condim 3, the
    robot colliding with the floor only, the same floor and the same visual settings.
  - Feet are the named sphere geoms of the calf bodies; every other base/thigh/calf geom touching the floor
    is a collision, and a base or hip contact ends the episode.
-->
<mujoco model="unitree_go2">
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
    <motor ctrlrange="-23.7 23.7"/>
    <default class="abduction">
      <joint axis="1 0 0" range="-1.0472 1.0472"/>
    </default>
    <default class="hip">
      <joint axis="0 1 0"/>
      <default class="front_hip">
        <joint range="-1.5708 3.4907"/>
      </default>
      <default class="rear_hip">
        <joint range="-0.5236 4.5379"/>
      </default>
    </default>
    <default class="knee">
      <joint axis="0 1 0" range="-2.7227 -0.83776"/>
      <motor ctrlrange="-45.43 45.43"/>
    </default>
    <default class="collision">
      <geom contype="0" conaffinity="1" condim="3" friction="0.8 0.02 0.01" rgba="0.35 0.35 0.4 1"/>
      <default class="foot">
        <geom type="sphere" size="0.022" friction="0.8 0.02 0.01" rgba="0.1 0.1 0.1 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" contype="1" conaffinity="0" condim="3" friction="1.0 0.005 0.0001" material="floor"/>
    <body name="base" pos="0 0 0.42">
      <freejoint name="root"/>
      <inertial pos="0.021112 0 -0.005366" quat="-0.000543471 0.713435 -0.00173769 0.700719" mass="6.921" diaginertia="0.107027 0.0980771 0.0244531"/>
      <geom name="base" class="collision" type="box" size="0.1881 0.04675 0.057"/>
      <geom name="head" class="collision" type="cylinder" size="0.05 0.045" pos="0.285 0 0.01"/>
      <body name="FR_hip" pos="0.1934 -0.0465 0">
        <inertial pos="-0.0054 -0.00194 -0.000105" quat="0.498237 0.505462 0.499245 0.497014" mass="0.678" diaginertia="0.00088403 0.000596003 0.000479967"/>
        <joint name="FR_hip_joint" class="abduction"/>
        <geom class="collision" type="cylinder" size="0.046 0.02" pos="0 -0.08 0" quat="0.707107 0.707107 0 0"/>
        <body name="FR_thigh" pos="0 -0.0955 0">
          <inertial pos="-0.00374 0.0223 -0.0327" quat="0.551623 -0.0200632 0.0847635 0.829533" mass="1.152" diaginertia="0.00594973 0.00584149 0.000878787"/>
          <joint name="FR_thigh_joint" class="front_hip"/>
          <geom class="collision" type="box" size="0.017 0.01225 0.1065" pos="0 0 -0.1065"/>
          <body name="FR_calf" pos="0 0 -0.213">
            <inertial pos="0.00629595 0.000622121 -0.141417" quat="0.703508 -0.00450087 0.00154099 0.710672" mass="0.241352" diaginertia="0.0014901 0.00146356 5.31397e-05"/>
            <joint name="FR_calf_joint" class="knee"/>
            <geom class="collision" type="capsule" size="0.012" fromto="0 0 0 0.02 0 -0.12"/>
            <geom class="collision" type="capsule" size="0.011" fromto="0.02 0 -0.12 0 0 -0.19"/>
            <geom name="FR" class="foot" pos="-0.002 0 -0.213"/>
          </body>
        </body>
      </body>
      <body name="FL_hip" pos="0.1934 0.0465 0">
        <inertial pos="-0.0054 0.00194 -0.000105" quat="0.497014 0.499245 0.505462 0.498237" mass="0.678" diaginertia="0.00088403 0.000596003 0.000479967"/>
        <joint name="FL_hip_joint" class="abduction"/>
        <geom class="collision" type="cylinder" size="0.046 0.02" pos="0 0.08 0" quat="0.707107 0.707107 0 0"/>
        <body name="FL_thigh" pos="0 0.0955 0">
          <inertial pos="-0.00374 -0.0223 -0.0327" quat="0.829533 0.0847635 -0.0200632 0.551623" mass="1.152" diaginertia="0.00594973 0.00584149 0.000878787"/>
          <joint name="FL_thigh_joint" class="front_hip"/>
          <geom class="collision" type="box" size="0.017 0.01225 0.1065" pos="0 0 -0.1065"/>
          <body name="FL_calf" pos="0 0 -0.213">
            <inertial pos="0.00629595 -0.000622121 -0.141417" quat="0.710672 0.00154099 -0.00450087 0.703508" mass="0.241352" diaginertia="0.0014901 0.00146356 5.31397e-05"/>
            <joint name="FL_calf_joint" class="knee"/>
            <geom class="collision" type="capsule" size="0.012" fromto="0 0 0 0.02 0 -0.12"/>
            <geom class="collision" type="capsule" size="0.011" fromto="0.02 0 -0.12 0 0 -0.19"/>
            <geom name="FL" class="foot" pos="-0.002 0 -0.213"/>
          </body>
        </body>
      </body>
      <body name="RR_hip" pos="-0.1934 -0.0465 0">
        <inertial pos="0.0054 -0.00194 -0.000105" quat="0.499245 0.497014 0.498237 0.505462" mass="0.678" diaginertia="0.00088403 0.000596003 0.000479967"/>
        <joint name="RR_hip_joint" class="abduction"/>
        <geom class="collision" type="cylinder" size="0.046 0.02" pos="0 -0.08 0" quat="0.707107 0.707107 0 0"/>
        <body name="RR_thigh" pos="0 -0.0955 0">
          <inertial pos="-0.00374 0.0223 -0.0327" quat="0.551623 -0.0200632 0.0847635 0.829533" mass="1.152" diaginertia="0.00594973 0.00584149 0.000878787"/>
          <joint name="RR_thigh_joint" class="rear_hip"/>
          <geom class="collision" type="box" size="0.017 0.01225 0.1065" pos="0 0 -0.1065"/>
          <body name="RR_calf" pos="0 0 -0.213">
            <inertial pos="0.00629595 0.000622121 -0.141417" quat="0.703508 -0.00450087 0.00154099 0.710672" mass="0.241352" diaginertia="0.0014901 0.00146356 5.31397e-05"/>
            <joint name="RR_calf_joint" class="knee"/>
            <geom class="collision" type="capsule" size="0.012" fromto="0 0 0 0.02 0 -0.12"/>
            <geom class="collision" type="capsule" size="0.011" fromto="0.02 0 -0.12 0 0 -0.19"/>
            <geom name="RR" class="foot" pos="-0.002 0 -0.213"/>
          </body>
        </body>
      </body>
      <body name="RL_hip" pos="-0.1934 0.0465 0">
        <inertial pos="0.0054 0.00194 -0.000105" quat="0.505462 0.498237 0.497014 0.499245" mass="0.678" diaginertia="0.00088403 0.000596003 0.000479967"/>
        <joint name="RL_hip_joint" class="abduction"/>
        <geom class="collision" type="cylinder" size="0.046 0.02" pos="0 0.08 0" quat="0.707107 0.707107 0 0"/>
        <body name="RL_thigh" pos="0 0.0955 0">
          <inertial pos="-0.00374 -0.0223 -0.0327" quat="0.829533 0.0847635 -0.0200632 0.551623" mass="1.152" diaginertia="0.00594973 0.00584149 0.000878787"/>
          <joint name="RL_thigh_joint" class="rear_hip"/>
          <geom class="collision" type="box" size="0.017 0.01225 0.1065" pos="0 0 -0.1065"/>
          <body name="RL_calf" pos="0 0 -0.213">
            <inertial pos="0.00629595 -0.000622121 -0.141417" quat="0.710672 0.00154099 -0.00450087 0.703508" mass="0.241352" diaginertia="0.0014901 0.00146356 5.31397e-05"/>
            <joint name="RL_calf_joint" class="knee"/>
            <geom class="collision" type="capsule" size="0.012" fromto="0 0 0 0.02 0 -0.12"/>
            <geom class="collision" type="capsule" size="0.011" fromto="0.02 0 -0.12 0 0 -0.19"/>
            <geom name="RL" class="foot" pos="-0.002 0 -0.213"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="FR_hip" joint="FR_hip_joint" class="abduction"/>
    <motor name="FR_thigh" joint="FR_thigh_joint" class="hip"/>
    <motor name="FR_calf" joint="FR_calf_joint" class="knee"/>
    <motor name="FL_hip" joint="FL_hip_joint" class="abduction"/>
    <motor name="FL_thigh" joint="FL_thigh_joint" class="hip"/>
    <motor name="FL_calf" joint="FL_calf_joint" class="knee"/>
    <motor name="RR_hip" joint="RR_hip_joint" class="abduction"/>
    <motor name="RR_thigh" joint="RR_thigh_joint" class="hip"/>
    <motor name="RR_calf" joint="RR_calf_joint" class="knee"/>
    <motor name="RL_hip" joint="RL_hip_joint" class="abduction"/>
    <motor name="RL_thigh" joint="RL_thigh_joint" class="hip"/>
    <motor name="RL_calf" joint="RL_calf_joint" class="knee"/>
  </actuator>
</mujoco>
