<?xml version="1.0"?>
<!-- sparq-replay's own parallel-jaw gripper: a palm and two prismatic fingers.
     Merged at load time onto the UR5's tool0 frame (z along the tool axis).
     Finger travel: 0 (closed on the centre line) to 0.045 m from the centre. -->
<robot name="sparq_gripper">
  <link name="gripper_palm">
    <inertial>
      <origin xyz="0 0 0.015"/>
      <mass value="0.3"/>
      <inertia ixx="3e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="3e-4"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.015"/>
      <geometry><box size="0.04 0.12 0.03"/></geometry>
      <material name="grey"><color rgba="0.4 0.4 0.4 1"/></material>
    </visual>
    <collision>
      <origin xyz="0 0 0.015"/>
      <geometry><box size="0.04 0.12 0.03"/></geometry>
    </collision>
  </link>
  <link name="finger_left">
    <inertial>
      <origin xyz="0 0 0.025"/>
      <mass value="0.05"/>
      <inertia ixx="2e-5" ixy="0" ixz="0" iyy="2e-5" iyz="0" izz="5e-6"/>
    </inertial>
    <visual>
      <origin xyz="0 0.005 0.025"/>
      <geometry><box size="0.025 0.01 0.05"/></geometry>
      <material name="dark"><color rgba="0.15 0.15 0.15 1"/></material>
    </visual>
    <collision>
      <origin xyz="0 0.005 0.025"/>
      <geometry><box size="0.025 0.01 0.05"/></geometry>
    </collision>
  </link>
  <link name="finger_right">
    <inertial>
      <origin xyz="0 0 0.025"/>
      <mass value="0.05"/>
      <inertia ixx="2e-5" ixy="0" ixz="0" iyy="2e-5" iyz="0" izz="5e-6"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.005 0.025"/>
      <geometry><box size="0.025 0.01 0.05"/></geometry>
      <material name="dark"><color rgba="0.15 0.15 0.15 1"/></material>
    </visual>
    <collision>
      <origin xyz="0 -0.005 0.025"/>
      <geometry><box size="0.025 0.01 0.05"/></geometry>
    </collision>
  </link>
  <link name="gripper_tcp">
    <inertial>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="finger_left_joint" type="prismatic">
    <parent link="gripper_palm"/>
    <child link="finger_left"/>
    <origin xyz="0 0 0.03"/>
    <axis xyz="0 1 0"/>
    <limit effort="40" lower="0.0" upper="0.045" velocity="0.5"/>
  </joint>
  <joint name="finger_right_joint" type="prismatic">
    <parent link="gripper_palm"/>
    <child link="finger_right"/>
    <origin xyz="0 0 0.03"/>
    <axis xyz="0 -1 0"/>
    <limit effort="40" lower="0.0" upper="0.045" velocity="0.5"/>
  </joint>
  <joint name="gripper_tcp_joint" type="fixed">
    <parent link="gripper_palm"/>
    <child link="gripper_tcp"/>
    <origin xyz="0 0 0.065"/>
  </joint>
</robot>
