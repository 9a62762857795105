<!-- kitchen: a dense kitchen scene built from primitives for openral_cfg (no meshes).
     Counters (top z=0.90) along the +x and +y walls, sink, stove, fridge, island, upper
     cabinets, and six graspable free bodies (obj_*). No robot: the runtime attaches the
     robot MJCF at the start pose from kitchen.yaml. Static geoms: contype=1 conaffinity=3;
     objects: contype=1 conaffinity=3; robots use contype=2 conaffinity=1 (no self-contacts). -->
<mujoco model="kitchen">
  <compiler angle="radian" autolimits="true"/>
  <!-- elliptic friction cones with impratio 10: a held object does not creep out of a
       two-finger grasp (pyramidal soft cones let it slide down ~2 cm/s at 10 N grip) -->
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <visual>
    <global offwidth="640" offheight="480"/>
    <quality shadowsize="0"/>
    <headlight ambient="0.25 0.25 0.25" diffuse="0.35 0.35 0.35"/>
  </visual>
  <default>
    <geom contype="1" conaffinity="3" friction="1.0 0.005 0.0001"/>
  </default>
  <asset>
    <texture name="floor_tex" type="2d" builtin="checker" width="256" height="256" rgb1="0.55 0.5 0.45" rgb2="0.42 0.38 0.34"/>
    <material name="floor_mat" texture="floor_tex" texrepeat="8 8"/>
    <texture name="tile_tex" type="2d" builtin="checker" width="128" height="128" rgb1="0.88 0.9 0.92" rgb2="0.75 0.8 0.85"/>
    <material name="tile_mat" texture="tile_tex" texrepeat="12 3"/>
    <material name="wall_mat" rgba="0.86 0.83 0.76 1"/>
    <material name="wall2_mat" rgba="0.78 0.82 0.8 1"/>
    <material name="top_mat" rgba="0.32 0.3 0.3 1" specular="0.4" shininess="0.6"/>
    <material name="top2_mat" rgba="0.85 0.84 0.8 1" specular="0.3"/>
    <material name="cab_mat" rgba="0.55 0.38 0.24 1"/>
    <material name="cab2_mat" rgba="0.25 0.35 0.45 1"/>
    <material name="door_mat" rgba="0.62 0.44 0.28 1"/>
    <material name="door2_mat" rgba="0.9 0.9 0.86 1"/>
    <material name="kick_mat" rgba="0.1 0.1 0.1 1"/>
    <material name="steel_mat" rgba="0.7 0.72 0.75 1" specular="0.8" shininess="0.8"/>
    <material name="fridge_mat" rgba="0.82 0.83 0.85 1" specular="0.6"/>
  </asset>
  <worldbody>
    <light name="sun" directional="true" pos="0 0 3" dir="0.3 0.2 -1" diffuse="0.5 0.5 0.5" castshadow="false"/>
    <light name="ceiling" pos="1.0 0.0 2.5" dir="0 0 -1" diffuse="0.45 0.45 0.42" attenuation="1 0.1 0" castshadow="false"/>
    <geom name="floor" type="plane" size="4 4 0.1" material="floor_mat"/>
    <geom name="wall_back" type="box" pos="2.025 0.0 1.3" size="0.025 2.0 1.3" material="wall_mat" />
    <geom name="wall_left" type="box" pos="0.275 2.025 1.3" size="1.775 0.025 1.3" material="wall_mat" />
    <geom name="wall_right" type="box" pos="0.275 -2.025 1.3" size="1.775 0.025 1.3" material="wall2_mat" />
    <geom name="wall_front" type="box" pos="-1.525 0.0 1.3" size="0.025 2.05 1.3" material="wall2_mat" />
    <geom name="backsplash" type="box" pos="1.995 -0.3 1.2" size="0.005 1.7 0.3" material="tile_mat" contype="0" conaffinity="0"/>
    <geom name="backsplash_side" type="box" pos="0.9 1.995 1.2" size="1.1 0.005 0.3" material="tile_mat" contype="0" conaffinity="0"/>
    <geom name="counter_back_top" type="box" pos="1.7 0.3 0.88" size="0.3 1.1 0.02" material="top_mat" />
    <geom name="counter_back_top2" type="box" pos="1.7 -1.65 0.88" size="0.3 0.35 0.02" material="top_mat" />
    <geom name="counter_sink_front" type="box" pos="1.45 -1.05 0.88" size="0.05 0.25 0.02" material="top_mat" />
    <geom name="counter_sink_back" type="box" pos="1.925 -1.05 0.88" size="0.075 0.25 0.02" material="top_mat" />
    <geom name="counter_back_cab" type="box" pos="1.715 0.3 0.48" size="0.285 1.1 0.38" material="cab_mat" />
    <geom name="counter_back_cab2" type="box" pos="1.715 -1.65 0.48" size="0.285 0.35 0.38" material="cab_mat" />
    <geom name="counter_sink_cab" type="box" pos="1.715 -1.05 0.38" size="0.285 0.25 0.28" material="cab_mat" />
    <geom name="counter_back_kick" type="box" pos="1.75 -0.3 0.05" size="0.25 1.7 0.05" material="kick_mat" />
    <geom name="sink_bottom" type="box" pos="1.675 -1.05 0.67" size="0.175 0.25 0.01" material="steel_mat" />
    <geom name="sink_wall_l" type="box" pos="1.675 -0.81 0.7875" size="0.175 0.01 0.1075" material="steel_mat" />
    <geom name="sink_wall_r" type="box" pos="1.675 -1.29 0.7875" size="0.175 0.01 0.1075" material="steel_mat" />
    <geom name="sink_wall_f" type="box" pos="1.51 -1.05 0.7875" size="0.01 0.25 0.1075" material="steel_mat" />
    <geom name="sink_wall_b" type="box" pos="1.84 -1.05 0.7875" size="0.01 0.25 0.1075" material="steel_mat" />
    <geom name="faucet_post" type="capsule" fromto="1.92 -1.05 0.9 1.92 -1.05 1.12" size="0.015" material="steel_mat"/>
    <geom name="faucet_spout" type="capsule" fromto="1.92 -1.05 1.12 1.76 -1.05 1.12" size="0.012" material="steel_mat"/>
    <geom name="stove" type="box" pos="1.7 1.075 0.906" size="0.25 0.275 0.006" rgba="0.05 0.05 0.06 1" />
    <geom name="burner0" type="cylinder" pos="1.58 0.94 0.913" size="0.06 0.002" rgba="0.35 0.05 0.03 1" contype="0" conaffinity="0"/>
    <geom name="burner1" type="cylinder" pos="1.58 1.21 0.913" size="0.075 0.002" rgba="0.35 0.05 0.03 1" contype="0" conaffinity="0"/>
    <geom name="burner2" type="cylinder" pos="1.82 0.94 0.913" size="0.06 0.002" rgba="0.35 0.05 0.03 1" contype="0" conaffinity="0"/>
    <geom name="burner3" type="cylinder" pos="1.82 1.21 0.913" size="0.075 0.002" rgba="0.35 0.05 0.03 1" contype="0" conaffinity="0"/>
    <geom name="oven_front" type="box" pos="1.425 1.075 0.475" size="0.005 0.275 0.325" rgba="0.12 0.12 0.13 1" />
    <geom name="oven_window" type="box" pos="1.4175 1.075 0.46" size="0.0025 0.195 0.16" rgba="0.02 0.02 0.02 1" contype="0" conaffinity="0"/>
    <geom name="door_back0" type="box" pos="1.4275 -1.65 0.48" size="0.0025 0.34 0.36" material="door_mat" contype="0" conaffinity="0"/>
    <geom name="handle_back0" type="box" pos="1.4175 -1.36 0.71" size="0.0075 0.01 0.09" material="steel_mat" contype="0" conaffinity="0"/>
    <geom name="door_back1" type="box" pos="1.4275 -0.5 0.48" size="0.0025 0.29 0.36" material="door_mat" contype="0" conaffinity="0"/>
    <geom name="handle_back1" type="box" pos="1.4175 -0.26 0.71" size="0.0075 0.01 0.09" material="steel_mat" contype="0" conaffinity="0"/>
    <geom name="door_back2" type="box" pos="1.4275 0.1 0.48" size="0.0025 0.29 0.36" material="door_mat" contype="0" conaffinity="0"/>
    <geom name="handle_back2" type="box" pos="1.4175 0.34 0.71" size="0.0075 0.01 0.09" material="steel_mat" contype="0" conaffinity="0"/>
    <geom name="door_back3" type="box" pos="1.4275 0.6 0.48" size="0.0025 0.19 0.36" material="door_mat" contype="0" conaffinity="0"/>
    <geom name="handle_back3" type="box" pos="1.4175 0.74 0.71" size="0.0075 0.01 0.09" material="steel_mat" contype="0" conaffinity="0"/>
    <geom name="counter_side_top" type="box" pos="0.9 1.7 0.88" size="1.1 0.3 0.02" material="top_mat" />
    <geom name="counter_side_cab" type="box" pos="0.9 1.715 0.48" size="1.1 0.285 0.38" material="cab_mat" />
    <geom name="counter_side_kick" type="box" pos="0.9 1.75 0.05" size="1.1 0.25 0.05" material="kick_mat" />
    <geom name="door_side0" type="box" pos="0.1 1.4275 0.48" size="0.29 0.0025 0.36" material="door2_mat" contype="0" conaffinity="0"/>
    <geom name="handle_side0" type="box" pos="0.34 1.4175 0.71" size="0.01 0.0075 0.09" material="steel_mat" contype="0" conaffinity="0"/>
    <geom name="door_side1" type="box" pos="0.7 1.4275 0.48" size="0.29 0.0025 0.36" material="door2_mat" contype="0" conaffinity="0"/>
    <geom name="handle_side1" type="box" pos="0.94 1.4175 0.71" size="0.01 0.0075 0.09" material="steel_mat" contype="0" conaffinity="0"/>
    <geom name="door_side2" type="box" pos="1.2 1.4275 0.48" size="0.19 0.0025 0.36" material="door2_mat" contype="0" conaffinity="0"/>
    <geom name="handle_side2" type="box" pos="1.34 1.4175 0.71" size="0.01 0.0075 0.09" material="steel_mat" contype="0" conaffinity="0"/>
    <geom name="upper_back" type="box" pos="1.825 -0.3 1.85" size="0.175 1.7 0.35" material="door_mat" />
    <geom name="upper_side" type="box" pos="0.9 1.825 1.85" size="1.1 0.175 0.35" material="door2_mat" />
    <geom name="upper_gap0" type="box" pos="1.6475 -1.4 1.85" size="0.0025 0.005 0.35" rgba="0.2 0.2 0.2 1" contype="0" conaffinity="0"/>
    <geom name="upper_gap1" type="box" pos="1.6475 -0.8 1.85" size="0.0025 0.005 0.35" rgba="0.2 0.2 0.2 1" contype="0" conaffinity="0"/>
    <geom name="upper_gap2" type="box" pos="1.6475 -0.2 1.85" size="0.0025 0.005 0.35" rgba="0.2 0.2 0.2 1" contype="0" conaffinity="0"/>
    <geom name="upper_gap3" type="box" pos="1.6475 0.4 1.85" size="0.0025 0.005 0.35" rgba="0.2 0.2 0.2 1" contype="0" conaffinity="0"/>
    <geom name="fridge" type="box" pos="-0.65 1.65 0.975" size="0.35 0.35 0.975" material="fridge_mat" />
    <geom name="fridge_gap" type="box" pos="-0.65 1.2975 1.205" size="0.35 0.0025 0.005" rgba="0.2 0.2 0.2 1" contype="0" conaffinity="0"/>
    <geom name="fridge_handle" type="box" pos="-0.39 1.2775 1.15" size="0.01 0.0175 0.45" material="steel_mat" contype="0" conaffinity="0"/>
    <geom name="island_top" type="box" pos="-0.2 -0.8 0.88" size="0.55 0.55 0.02" material="top2_mat" />
    <geom name="island_body" type="box" pos="-0.2 -0.8 0.43" size="0.5 0.5 0.43" material="cab2_mat" />
    <geom name="island_board" type="cylinder" pos="-0.2 -0.8 0.91" size="0.15 0.01" rgba="0.6 0.4 0.2 1" />
    <geom name="kettle" type="cylinder" pos="1.58 1.21 1.0" size="0.07 0.09" rgba="0.8 0.1 0.1 1" />
    <geom name="toaster" type="box" pos="0.325 1.69 0.99" size="0.125 0.09 0.09" rgba="0.75 0.75 0.78 1" />
    <body name="obj_mug" pos="1.63 0.3 0.9005" quat="-0.17365 0.0 0.0 0.98481">
      <freejoint/>
      <geom name="obj_mug_body" type="cylinder" pos="0 0 0.045" size="0.04 0.045" rgba="0.8 0.15 0.12 1" mass="0.25" contype="1" conaffinity="3" friction="1.0 0.01 0.001" condim="4"/>
      <geom type="box" pos="0.05 0 0.075" size="0.012 0.006 0.005" rgba="0.8 0.15 0.12 1" mass="0.01" contype="1" conaffinity="3" friction="1.0 0.01 0.001" condim="4"/>
      <geom type="box" pos="0.05 0 0.025" size="0.012 0.006 0.005" rgba="0.8 0.15 0.12 1" mass="0.01" contype="1" conaffinity="3" friction="1.0 0.01 0.001" condim="4"/>
      <geom type="box" pos="0.062 0 0.05" size="0.005 0.006 0.03" rgba="0.8 0.15 0.12 1" mass="0.01" contype="1" conaffinity="3" friction="1.0 0.01 0.001" condim="4"/>
    </body>
    <body name="obj_bowl" pos="1.8 -0.62 0.9005" quat="1.0 0.0 0.0 0.0">
      <freejoint/>
      <geom name="obj_bowl_base" type="cylinder" pos="0 0 0.004" size="0.035 0.004" rgba="0.2 0.4 0.8 1" mass="0.09" contype="1" conaffinity="3" friction="1.0 0.01 0.001" condim="4"/>
      <geom type="box" pos="0.04934 0.0 0.02648" quat="0.95372 0.0 0.30071 0.0" size="0.004 0.025 0.026" rgba="0.2 0.4 0.8 1" mass="0.02" contype="1" conaffinity="3" friction="1.0 0.01 0.001" condim="4"/>
      <geom type="box" pos="0.03489 0.03489 0.02648" quat="0.88112 -0.11508 0.27782 0.36497" size="0.004 0.025 0.026" rgba="0.2 0.4 0.8 1" mass="0.02" contype="1" conaffinity="3" friction="1.0 0.01 0.001" condim="4"/>
      <geom type="box" pos="0.0 0.04934 0.02648" quat="0.67438 -0.21263 0.21263 0.67438" size="0.004 0.025 0.026" rgba="0.2 0.4 0.8 1" mass="0.02" contype="1" conaffinity="3" friction="1.0 0.01 0.001" condim="4"/>
      <geom type="box" pos="-0.03489 0.03489 0.02648" quat="0.36497 -0.27782 0.11508 0.88112" size="0.004 0.025 0.026" rgba="0.2 0.4 0.8 1" mass="0.02" contype="1" conaffinity="3" friction="1.0 0.01 0.001" condim="4"/>
      <geom type="box" pos="-0.04934 0.0 0.02648" quat="0.0 -0.30071 0.0 0.95372" size="0.004 0.025 0.026" rgba="0.2 0.4 0.8 1" mass="0.02" contype="1" conaffinity="3" friction="1.0 0.01 0.001" condim="4"/>
      <geom type="box" pos="-0.03489 -0.03489 0.02648" quat="-0.36497 -0.27782 -0.11508 0.88112" size="0.004 0.025 0.026" rgba="0.2 0.4 0.8 1" mass="0.02" contype="1" conaffinity="3" friction="1.0 0.01 0.001" condim="4"/>
      <geom type="box" pos="0.0 -0.04934 0.02648" quat="-0.67438 -0.21263 -0.21263 0.67438" size="0.004 0.025 0.026" rgba="0.2 0.4 0.8 1" mass="0.02" contype="1" conaffinity="3" friction="1.0 0.01 0.001" condim="4"/>
      <geom type="box" pos="0.03489 -0.03489 0.02648" quat="-0.88112 -0.11508 -0.27782 0.36497" size="0.004 0.025 0.026" rgba="0.2 0.4 0.8 1" mass="0.02" contype="1" conaffinity="3" friction="1.0 0.01 0.001" condim="4"/>
    </body>
    <body name="obj_apple" pos="1.56 -0.46 0.9005" quat="1.0 0.0 0.0 0.0">
      <freejoint/>
      <geom name="obj_apple_body" type="sphere" pos="0 0 0.042" size="0.04" rgba="0.75 0.1 0.1 1" mass="0.17" contype="1" conaffinity="3" friction="1.0 0.01 0.001" condim="4"/>
      <geom type="cylinder" pos="0 0 0.002" size="0.022 0.002" rgba="0.75 0.1 0.1 1" mass="0.01" contype="1" conaffinity="3" friction="1.0 0.01 0.001" condim="4"/>
      <geom type="capsule" fromto="0 0 0.08 0.004 0 0.092" size="0.003" rgba="0.3 0.2 0.1 1" mass="0.001" contype="0" conaffinity="0"/>
    </body>
    <body name="obj_bottle" pos="1.86 0.06 0.9005" quat="1.0 0.0 0.0 0.0">
      <freejoint/>
      <geom name="obj_bottle_body" type="cylinder" pos="0 0 0.055" size="0.03 0.055" rgba="0.1 0.55 0.25 1" mass="0.32" contype="1" conaffinity="3" friction="1.0 0.01 0.001" condim="4"/>
      <geom type="cylinder" pos="0 0 0.13" size="0.012 0.02" rgba="0.1 0.55 0.25 1" mass="0.02" contype="1" conaffinity="3" friction="1.0 0.01 0.001" condim="4"/>
      <geom type="cylinder" pos="0 0 0.155" size="0.013 0.006" rgba="0.9 0.9 0.9 1" mass="0.005" contype="1" conaffinity="3" friction="1.0 0.01 0.001" condim="4"/>
    </body>
    <body name="obj_can" pos="1.68 0.58 0.9005" quat="1.0 0.0 0.0 0.0">
      <freejoint/>
      <geom name="obj_can_body" type="cylinder" pos="0 0 0.06" size="0.033 0.06" rgba="0.85 0.85 0.88 1" mass="0.33" contype="1" conaffinity="3" friction="1.0 0.01 0.001" condim="4"/>
      <geom type="cylinder" pos="0 0 0.06" size="0.0335 0.035" rgba="0.1 0.3 0.8 1" mass="0.001" contype="0" conaffinity="0"/>
    </body>
    <body name="obj_banana" pos="1.84 0.36 0.9005" quat="0.96593 0.0 0.0 0.25882">
      <freejoint/>
      <geom name="obj_banana_mid" type="capsule" fromto="-0.03 0 0.018 0.03 0 0.018" size="0.018" rgba="0.95 0.85 0.2 1" mass="0.06" contype="1" conaffinity="3" friction="1.0 0.01 0.001" condim="4"/>
      <geom type="capsule" fromto="-0.03 0 0.018 -0.08 0.025 0.016" size="0.016" rgba="0.95 0.85 0.2 1" mass="0.045" contype="1" conaffinity="3" friction="1.0 0.01 0.001" condim="4"/>
      <geom type="capsule" fromto="0.03 0 0.018 0.08 0.025 0.016" size="0.016" rgba="0.95 0.85 0.2 1" mass="0.045" contype="1" conaffinity="3" friction="1.0 0.01 0.001" condim="4"/>
    </body>
  </worldbody>
</mujoco>
