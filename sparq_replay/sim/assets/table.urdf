<?xml version="1.0"?>
<!-- sparq-replay's table top: a 1.2 m x 1.2 m slab whose upper face is z = 0. -->
<robot name="sparq_table">
  <link name="table">
    <contact><lateral_friction value="0.8"/></contact>
    <inertial>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.4 0 -0.02"/>
      <geometry><box size="1.2 1.2 0.04"/></geometry>
      <material name="wood"><color rgba="0.75 0.6 0.4 1"/></material>
    </visual>
    <collision>
      <origin xyz="0.4 0 -0.02"/>
      <geometry><box size="1.2 1.2 0.04"/></geometry>
    </collision>
  </link>
</robot>
