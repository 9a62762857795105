<!-- panda_mobile: holonomic base + mast + Franka Panda arm + two-finger gripper.
     Written from primitives for openral_cfg (no meshes). Kinematics follow the public Franka
     Panda parameters; every body frame equals the matching robot.yaml link frame. -->
<mujoco model="panda_mobile">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast"/>
  <worldbody>
    <body name="mobilebase0_root">
      <body name="mobilebase0_base">
        <inertial pos="0 0 0.15" mass="40" diaginertia="1.2 1.5 2.0"/>
        <joint name="mobilebase0_joint_mobile_forward" type="slide" axis="1 0 0" range="-10 10" armature="1" damping="50"/>
        <joint name="mobilebase0_joint_mobile_side" type="slide" axis="0 1 0" range="-10 10" armature="1" damping="50"/>
        <joint name="mobilebase0_joint_mobile_yaw" type="hinge" axis="0 0 1" limited="false" armature="1" damping="20"/>
        <geom type="box" pos="0 0 0.165" size="0.3 0.25 0.135" rgba="0.22 0.22 0.25 1" contype="2" conaffinity="1"/>
        <geom type="box" pos="0 0 0.29" size="0.29 0.24 0.01" rgba="0.55 0.55 0.6 1" contype="2" conaffinity="1"/>
        <geom type="cylinder" pos="0.2 0.2 0.065" quat="0.7071067811865476 0.7071067811865476 0 0" size="0.06 0.035" rgba="0.05 0.05 0.05 1" contype="0" conaffinity="0"/>
        <geom type="cylinder" pos="0.2 -0.2 0.065" quat="0.7071067811865476 0.7071067811865476 0 0" size="0.06 0.035" rgba="0.05 0.05 0.05 1" contype="0" conaffinity="0"/>
        <geom type="cylinder" pos="-0.2 0.2 0.065" quat="0.7071067811865476 0.7071067811865476 0 0" size="0.06 0.035" rgba="0.05 0.05 0.05 1" contype="0" conaffinity="0"/>
        <geom type="cylinder" pos="-0.2 -0.2 0.065" quat="0.7071067811865476 0.7071067811865476 0 0" size="0.06 0.035" rgba="0.05 0.05 0.05 1" contype="0" conaffinity="0"/>
        <body name="mobilebase0_support" pos="0.0 0.0 0.3">
          <inertial pos="-0.28 0 0.6" mass="6" diaginertia="0.8 0.8 0.05"/>
          <geom type="box" pos="-0.28 0 0.58" size="0.025 0.04 0.58" rgba="0.7 0.72 0.75 1" contype="2" conaffinity="1"/>
          <geom type="box" pos="-0.28 0 1.18" size="0.02 0.44 0.02" rgba="0.7 0.72 0.75 1" contype="2" conaffinity="1"/>
          <geom type="box" pos="-0.16 0.42 1.18" size="0.12 0.02 0.015" rgba="0.7 0.72 0.75 1" contype="2" conaffinity="1"/>
          <geom type="box" pos="-0.16 -0.42 1.18" size="0.12 0.02 0.015" rgba="0.7 0.72 0.75 1" contype="2" conaffinity="1"/>
          <geom type="box" pos="-0.21 0.11 0.96" size="0.05 0.11 0.012" rgba="0.7 0.72 0.75 1" contype="2" conaffinity="1"/>
          <geom type="box" pos="-0.03 0.42 1.16" size="0.02 0.03 0.015" rgba="0.1 0.1 0.1 1" contype="0" conaffinity="0"/>
          <camera name="robot0_agentview_left" pos="-0.03 0.42 1.16" xyaxes="-0.4420059671 -0.8970121097 0.0 0.5279466919 -0.2601476453 0.80845253" fovy="60.0"/>
          <geom type="box" pos="-0.03 -0.42 1.16" size="0.02 0.03 0.015" rgba="0.1 0.1 0.1 1" contype="0" conaffinity="0"/>
          <camera name="robot0_agentview_right" pos="-0.03 -0.42 1.16" xyaxes="0.4420059671 -0.8970121097 0.0 0.5279466919 0.2601476453 0.80845253" fovy="60.0"/>
          <!-- depth camera mast: high and central, so it sees past the arm at home -->
          <geom type="box" pos="-0.28 0 1.32" size="0.02 0.02 0.14" rgba="0.7 0.72 0.75 1" contype="2" conaffinity="1"/>
          <geom type="box" pos="-0.165 0 1.472" size="0.115 0.02 0.01" rgba="0.7 0.72 0.75 1" contype="2" conaffinity="1"/>
          <geom type="box" pos="-0.05 0 1.45" size="0.03 0.02 0.012" rgba="0.1 0.1 0.1 1" contype="0" conaffinity="0"/>
          <camera name="robot0_front_depth" pos="-0.05 0.0 1.45" xyaxes="0.0000000000 -1.0000000000 0.0000000000 0.7719302356 0.0000000000 0.6357072529" fovy="58.0"/>
          <body name="mobilebase0_column" pos="0.1 0.0 0.0">
            <inertial pos="0 0 0.0715" mass="3" diaginertia="0.01 0.01 0.01"/>
            <geom type="cylinder" pos="0 0 0.0715" size="0.085 0.0715" rgba="0.3 0.3 0.33 1" contype="2" conaffinity="1"/>
            <body name="robot0_link0" pos="0 0 0.143">
              <inertial pos="-0.04 0.0 0.06" mass="2.9" diaginertia="0.0164816667 0.0164816667 0.0164816667"/>
              <geom type="capsule" fromto="0.0 0.0 0.02 0.0 0.0 0.11" size="0.075" rgba="0.93 0.93 0.93 1" contype="2" conaffinity="1"/>
              <geom type="capsule" fromto="-0.06 0.0 0.03 -0.06 0.0 0.08" size="0.045" rgba="0.18 0.18 0.2 1" contype="2" conaffinity="1"/>
              <body name="robot0_link1" pos="0.0 0.0 0.333" quat="1.0 0.0 0.0 0.0" gravcomp="1">
                <inertial pos="0.0 0.0 -0.105" mass="2.74" diaginertia="0.0115308333 0.0115308333 0.0115308333"/>
                <joint name="robot0_joint1" type="hinge" axis="0 0 1" range="-2.8973 2.8973" armature="0.1" damping="1.0" frictionloss="0.05"/>
                <geom type="capsule" fromto="0.0 0.0 -0.19 0.0 0.0 -0.02" size="0.06" rgba="0.93 0.93 0.93 1" contype="2" conaffinity="1"/>
                <body name="robot0_link2" pos="0.0 0.0 0.0" quat="0.7071067812 -0.7071067812 0.0 0.0" gravcomp="1">
                  <inertial pos="0.0 -0.09 0.0" mass="2.74" diaginertia="0.01233 0.01233 0.01233"/>
                  <joint name="robot0_joint2" type="hinge" axis="0 0 1" range="-1.7628 1.7628" armature="0.1" damping="1.0" frictionloss="0.05"/>
                  <geom type="capsule" fromto="0.0 0.0 0.0 0.0 -0.18 0.0" size="0.06" rgba="0.93 0.93 0.93 1" contype="2" conaffinity="1"/>
                  <body name="robot0_link3" pos="0.0 -0.316 0.0" quat="0.7071067812 0.7071067812 0.0 0.0" gravcomp="1">
                    <inertial pos="0.0 0.0 -0.09" mass="2.38" diaginertia="0.0074870833 0.0074870833 0.0074870833"/>
                    <joint name="robot0_joint3" type="hinge" axis="0 0 1" range="-2.8973 2.8973" armature="0.1" damping="1.0" frictionloss="0.05"/>
                    <geom type="capsule" fromto="0.0 0.0 -0.16 0.0 0.0 -0.02" size="0.055" rgba="0.93 0.93 0.93 1" contype="2" conaffinity="1"/>
                    <geom type="capsule" fromto="0.0 0.0 0.0 0.0825 0.0 0.0" size="0.05" rgba="0.18 0.18 0.2 1" contype="2" conaffinity="1"/>
                    <body name="robot0_link4" pos="0.0825 0.0 0.0" quat="0.7071067812 0.7071067812 0.0 0.0" gravcomp="1">
                      <inertial pos="-0.04125 0.055 0.0" mass="2.43" diaginertia="0.0075038906 0.0075038906 0.0075038906"/>
                      <joint name="robot0_joint4" type="hinge" axis="0 0 1" range="-3.0718 -0.0698" armature="0.1" damping="1.0" frictionloss="0.05"/>
                      <geom type="capsule" fromto="0.0 0.0 0.0 -0.0825 0.11 0.0" size="0.055" rgba="0.93 0.93 0.93 1" contype="2" conaffinity="1"/>
                      <body name="robot0_link5" pos="-0.0825 0.384 0.0" quat="0.7071067812 -0.7071067812 0.0 0.0" gravcomp="1">
                        <inertial pos="0.0 0.0 -0.145" mass="3.5" diaginertia="0.0198041667 0.0198041667 0.0198041667"/>
                        <joint name="robot0_joint5" type="hinge" axis="0 0 1" range="-2.8973 2.8973" armature="0.1" damping="1.0" frictionloss="0.05"/>
                        <geom type="capsule" fromto="0.0 0.0 -0.26 0.0 0.0 -0.03" size="0.05" rgba="0.93 0.93 0.93 1" contype="2" conaffinity="1"/>
                        <geom type="capsule" fromto="0.0 0.07 -0.23 0.0 0.07 -0.1" size="0.035" rgba="0.18 0.18 0.2 1" contype="2" conaffinity="1"/>
                        <body name="robot0_link6" pos="0.0 0.0 0.0" quat="0.7071067812 0.7071067812 0.0 0.0" gravcomp="1">
                          <inertial pos="0.044 0.0 -0.02" mass="1.47" diaginertia="0.00278614 0.00278614 0.00278614"/>
                          <joint name="robot0_joint6" type="hinge" axis="0 0 1" range="-0.0175 3.7525" armature="0.1" damping="1.0" frictionloss="0.05"/>
                          <geom type="capsule" fromto="0.0 0.0 -0.02 0.088 0.0 -0.02" size="0.05" rgba="0.93 0.93 0.93 1" contype="2" conaffinity="1"/>
                          <body name="robot0_link7" pos="0.088 0.0 0.0" quat="0.7071067812 0.7071067812 0.0 0.0" gravcomp="1">
                            <inertial pos="0.0 0.0 0.03" mass="0.45" diaginertia="0.000995625 0.000995625 0.000995625"/>
                            <joint name="robot0_joint7" type="hinge" axis="0 0 1" range="-2.8973 2.8973" armature="0.1" damping="1.0" frictionloss="0.05"/>
                            <geom type="capsule" fromto="0.0 0.0 -0.03 0.0 0.0 0.09" size="0.045" rgba="0.93 0.93 0.93 1" contype="2" conaffinity="1"/>
                            <body name="robot0_link8" pos="0 0 0.107">
                              <body name="robot0_hand" quat="0.9238795325 0.0 0.0 -0.3826834324" gravcomp="1">
                                <inertial pos="0 0 0.03" mass="0.73" diaginertia="0.0025 0.001 0.0022"/>
                                <geom type="box" pos="0 0 0.03" size="0.025 0.095 0.03" rgba="0.93 0.93 0.93 1" contype="2" conaffinity="1"/>
                                <geom type="cylinder" pos="0 0 0.004" size="0.04 0.004" rgba="0.18 0.18 0.2 1" contype="2" conaffinity="1"/>
                                <geom type="box" pos="0.05 0 0.0" size="0.012 0.02 0.012" rgba="0.18 0.18 0.2 1" contype="0" conaffinity="0"/>
                                <camera name="robot0_eye_in_hand" pos="0.05 0 0.0" xyaxes="0 1 0 1 0 0" fovy="75"/>
                                <body name="gripper0_leftfinger" pos="0 0 0.0584" gravcomp="1">
                                  <inertial pos="0 0.01 0.027" mass="0.015" diaginertia="4e-06 4e-06 1.5e-06"/>
                                  <joint name="gripper0_right_finger_joint1" type="slide" axis="0 1.0 0" range="0 0.05" armature="0.01" damping="2.0"/>
                                  <geom type="box" pos="0 0.01 0.027" size="0.011 0.01 0.027" rgba="0.18 0.18 0.2 1" friction="1.5 0.02 0.001" condim="4" contype="2" conaffinity="1"/>
                                </body>
                                <body name="gripper0_rightfinger" pos="0 0 0.0584" gravcomp="1">
                                  <inertial pos="0 -0.01 0.027" mass="0.015" diaginertia="4e-06 4e-06 1.5e-06"/>
                                  <joint name="gripper0_right_finger_joint2" type="slide" axis="0 -1.0 0" range="0 0.05" armature="0.01" damping="2.0"/>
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
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="mobilebase0_act_forward" joint="mobilebase0_joint_mobile_forward" kp="20000" dampratio="1.0" ctrlrange="-10 10" forcerange="-3000 3000"/>
    <position name="mobilebase0_act_side" joint="mobilebase0_joint_mobile_side" kp="20000" dampratio="1.0" ctrlrange="-10 10" forcerange="-3000 3000"/>
    <position name="mobilebase0_act_yaw" joint="mobilebase0_joint_mobile_yaw" kp="8000" dampratio="1.0" ctrllimited="false" forcerange="-1500 1500"/>
    <position name="robot0_act_joint1" joint="robot0_joint1" kp="2000" dampratio="1.0" ctrlrange="-2.8973 2.8973" forcerange="-87.0 87.0"/>
    <position name="robot0_act_joint2" joint="robot0_joint2" kp="2000" dampratio="1.0" ctrlrange="-1.7628 1.7628" forcerange="-87.0 87.0"/>
    <position name="robot0_act_joint3" joint="robot0_joint3" kp="1500" dampratio="1.0" ctrlrange="-2.8973 2.8973" forcerange="-87.0 87.0"/>
    <position name="robot0_act_joint4" joint="robot0_joint4" kp="1500" dampratio="1.0" ctrlrange="-3.0718 -0.0698" forcerange="-87.0 87.0"/>
    <position name="robot0_act_joint5" joint="robot0_joint5" kp="600" dampratio="1.0" ctrlrange="-2.8973 2.8973" forcerange="-12.0 12.0"/>
    <position name="robot0_act_joint6" joint="robot0_joint6" kp="600" dampratio="1.0" ctrlrange="-0.0175 3.7525" forcerange="-12.0 12.0"/>
    <position name="robot0_act_joint7" joint="robot0_joint7" kp="400" dampratio="1.0" ctrlrange="-2.8973 2.8973" forcerange="-12.0 12.0"/>
    <position name="gripper0_act_finger_joint1" joint="gripper0_right_finger_joint1" kp="300" dampratio="1.0" ctrlrange="0 0.05" forcerange="-70 70"/>
    <position name="gripper0_act_finger_joint2" joint="gripper0_right_finger_joint2" kp="300" dampratio="1.0" ctrlrange="0 0.05" forcerange="-70 70"/>
  </actuator>
</mujoco>
