<!-- franka_panda: fixed-base Franka Panda on a 0.45 m stand, two-finger gripper.
     Written from primitives for openral_cfg (no meshes). Kinematics follow the public Franka
     Panda parameters; every body frame equals the matching robot.yaml link frame. -->
<mujoco model="franka_panda">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast"/>
  <worldbody>
    <body name="panda_stand">
      <geom type="cylinder" pos="0 0 0.225" size="0.11 0.225" rgba="0.3 0.3 0.33 1" contype="2" conaffinity="1"/>
      <geom type="box" pos="0 0 0.01" size="0.2 0.2 0.01" rgba="0.2 0.2 0.22 1" contype="2" conaffinity="1"/>
      <body name="panda_link0" pos="0 0 0.45">
        <inertial pos="-0.04 0.0 0.06" mass="2.9" diaginertia="0.0164816667 0.0164816667 0.0164816667"/>
        <geom type="capsule" fromto="0.0 0.0 0.02 0.0 0.0 0.11" size="0.075" rgba="0.93 0.93 0.93 1" contype="2" conaffinity="1"/>
        <geom type="capsule" fromto="-0.06 0.0 0.03 -0.06 0.0 0.08" size="0.045" rgba="0.18 0.18 0.2 1" contype="2" conaffinity="1"/>
        <geom type="cylinder" fromto="-0.15 0 0 -0.15 0 1.2" size="0.02" rgba="0.7 0.72 0.75 1" contype="0" conaffinity="0"/>
        <geom type="capsule" fromto="-0.15 0 1.2 -0.02 0 1.2" size="0.015" rgba="0.7 0.72 0.75 1" contype="0" conaffinity="0"/>
        <camera name="top_camera" pos="-0.02 0.22 1.2" xyaxes="-0.3473143558 -0.9377487607 0.0 0.7544269165 -0.2794173765 0.5939410387" fovy="65.0"/>
        <body name="panda_link1" pos="0.0 0.0 0.333" quat="1.0 0.0 0.0 0.0" gravcomp="1">
          <inertial pos="0.0 0.0 -0.105" mass="2.74" diaginertia="0.0115308333 0.0115308333 0.0115308333"/>
          <joint name="panda_joint1" type="hinge" axis="0 0 1" range="-2.8973 2.8973" armature="0.1" damping="1.0" frictionloss="0.05"/>
          <geom type="capsule" fromto="0.0 0.0 -0.19 0.0 0.0 -0.02" size="0.06" rgba="0.93 0.93 0.93 1" contype="2" conaffinity="1"/>
          <body name="panda_link2" pos="0.0 0.0 0.0" quat="0.7071067812 -0.7071067812 0.0 0.0" gravcomp="1">
            <inertial pos="0.0 -0.09 0.0" mass="2.74" diaginertia="0.01233 0.01233 0.01233"/>
            <joint name="panda_joint2" type="hinge" axis="0 0 1" range="-1.7628 1.7628" armature="0.1" damping="1.0" frictionloss="0.05"/>
            <geom type="capsule" fromto="0.0 0.0 0.0 0.0 -0.18 0.0" size="0.06" rgba="0.93 0.93 0.93 1" contype="2" conaffinity="1"/>
            <body name="panda_link3" pos="0.0 -0.316 0.0" quat="0.7071067812 0.7071067812 0.0 0.0" gravcomp="1">
              <inertial pos="0.0 0.0 -0.09" mass="2.38" diaginertia="0.0074870833 0.0074870833 0.0074870833"/>
              <joint name="panda_joint3" type="hinge" axis="0 0 1" range="-2.8973 2.8973" armature="0.1" damping="1.0" frictionloss="0.05"/>
              <geom type="capsule" fromto="0.0 0.0 -0.16 0.0 0.0 -0.02" size="0.055" rgba="0.93 0.93 0.93 1" contype="2" conaffinity="1"/>
              <geom type="capsule" fromto="0.0 0.0 0.0 0.0825 0.0 0.0" size="0.05" rgba="0.18 0.18 0.2 1" contype="2" conaffinity="1"/>
              <body name="panda_link4" pos="0.0825 0.0 0.0" quat="0.7071067812 0.7071067812 0.0 0.0" gravcomp="1">
                <inertial pos="-0.04125 0.055 0.0" mass="2.43" diaginertia="0.0075038906 0.0075038906 0.0075038906"/>
                <joint name="panda_joint4" type="hinge" axis="0 0 1" range="-3.0718 -0.0698" armature="0.1" damping="1.0" frictionloss="0.05"/>
                <geom type="capsule" fromto="0.0 0.0 0.0 -0.0825 0.11 0.0" size="0.055" rgba="0.93 0.93 0.93 1" contype="2" conaffinity="1"/>
                <body name="panda_link5" pos="-0.0825 0.384 0.0" quat="0.7071067812 -0.7071067812 0.0 0.0" gravcomp="1">
                  <inertial pos="0.0 0.0 -0.145" mass="3.5" diaginertia="0.0198041667 0.0198041667 0.0198041667"/>
                  <joint name="panda_joint5" type="hinge" axis="0 0 1" range="-2.8973 2.8973" armature="0.1" damping="1.0" frictionloss="0.05"/>
                  <geom type="capsule" fromto="0.0 0.0 -0.26 0.0 0.0 -0.03" size="0.05" rgba="0.93 0.93 0.93 1" contype="2" conaffinity="1"/>
                  <geom type="capsule" fromto="0.0 0.07 -0.23 0.0 0.07 -0.1" size="0.035" rgba="0.18 0.18 0.2 1" contype="2" conaffinity="1"/>
                  <body name="panda_link6" pos="0.0 0.0 0.0" quat="0.7071067812 0.7071067812 0.0 0.0" gravcomp="1">
                    <inertial pos="0.044 0.0 -0.02" mass="1.47" diaginertia="0.00278614 0.00278614 0.00278614"/>
                    <joint name="panda_joint6" type="hinge" axis="0 0 1" range="-0.0175 3.7525" armature="0.1" damping="1.0" frictionloss="0.05"/>
                    <geom type="capsule" fromto="0.0 0.0 -0.02 0.088 0.0 -0.02" size="0.05" rgba="0.93 0.93 0.93 1" contype="2" conaffinity="1"/>
                    <body name="panda_link7" pos="0.088 0.0 0.0" quat="0.7071067812 0.7071067812 0.0 0.0" gravcomp="1">
                      <inertial pos="0.0 0.0 0.03" mass="0.45" diaginertia="0.000995625 0.000995625 0.000995625"/>
                      <joint name="panda_joint7" type="hinge" axis="0 0 1" range="-2.8973 2.8973" armature="0.1" damping="1.0" frictionloss="0.05"/>
                      <geom type="capsule" fromto="0.0 0.0 -0.03 0.0 0.0 0.09" size="0.045" rgba="0.93 0.93 0.93 1" contype="2" conaffinity="1"/>
                      <body name="panda_link8" pos="0 0 0.107">
                        <body name="panda_hand" quat="0.9238795325 0.0 0.0 -0.3826834324" gravcomp="1">
                          <inertial pos="0 0 0.03" mass="0.73" diaginertia="0.0025 0.001 0.0022"/>
                          <geom type="box" pos="0 0 0.03" size="0.025 0.095 0.03" rgba="0.93 0.93 0.93 1" contype="2" conaffinity="1"/>
                          <geom type="cylinder" pos="0 0 0.004" size="0.04 0.004" rgba="0.18 0.18 0.2 1" contype="2" conaffinity="1"/>
                          <geom type="box" pos="0.05 0 0.0" size="0.012 0.02 0.012" rgba="0.18 0.18 0.2 1" contype="0" conaffinity="0"/>
                          <camera name="wrist_camera" pos="0.05 0 0.0" xyaxes="0 1 0 1 0 0" fovy="75"/>
                          <body name="panda_leftfinger" pos="0 0 0.0584" gravcomp="1">
                            <inertial pos="0 0.01 0.027" mass="0.015" diaginertia="4e-06 4e-06 1.5e-06"/>
                            <joint name="panda_finger_joint1" type="slide" axis="0 1.0 0" range="0 0.04" armature="0.01" damping="2.0"/>
                            <geom type="box" pos="0 0.01 0.027" size="0.011 0.01 0.027" rgba="0.18 0.18 0.2 1" friction="1.5 0.02 0.001" condim="4" contype="2" conaffinity="1"/>
                          </body>
                          <body name="panda_rightfinger" pos="0 0 0.0584" gravcomp="1">
                            <inertial pos="0 -0.01 0.027" mass="0.015" diaginertia="4e-06 4e-06 1.5e-06"/>
                            <joint name="panda_finger_joint2" type="slide" axis="0 -1.0 0" range="0 0.04" armature="0.01" damping="2.0"/>
                            <geom type="box" pos="0 -0.01 0.027" size="0.011 0.01 0.027" rgba="0.18 0.18 0.2 1" friction="1.5 0.02 0.001" condim="4" contype="2" conaffinity="1"/>
                          </body>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="panda_act_joint1" joint="panda_joint1" kp="2000" dampratio="1.0" ctrlrange="-2.8973 2.8973" forcerange="-87.0 87.0"/>
    <position name="panda_act_joint2" joint="panda_joint2" kp="2000" dampratio="1.0" ctrlrange="-1.7628 1.7628" forcerange="-87.0 87.0"/>
    <position name="panda_act_joint3" joint="panda_joint3" kp="1500" dampratio="1.0" ctrlrange="-2.8973 2.8973" forcerange="-87.0 87.0"/>
    <position name="panda_act_joint4" joint="panda_joint4" kp="1500" dampratio="1.0" ctrlrange="-3.0718 -0.0698" forcerange="-87.0 87.0"/>
    <position name="panda_act_joint5" joint="panda_joint5" kp="600" dampratio="1.0" ctrlrange="-2.8973 2.8973" forcerange="-12.0 12.0"/>
    <position name="panda_act_joint6" joint="panda_joint6" kp="600" dampratio="1.0" ctrlrange="-0.0175 3.7525" forcerange="-12.0 12.0"/>
    <position name="panda_act_joint7" joint="panda_joint7" kp="400" dampratio="1.0" ctrlrange="-2.8973 2.8973" forcerange="-12.0 12.0"/>
    <position name="panda_act_finger_joint1" joint="panda_finger_joint1" kp="300" dampratio="1.0" ctrlrange="0 0.04" forcerange="-70 70"/>
    <position name="panda_act_finger_joint2" joint="panda_finger_joint2" kp="300" dampratio="1.0" ctrlrange="0 0.04" forcerange="-70 70"/>
  </actuator>
</mujoco>
