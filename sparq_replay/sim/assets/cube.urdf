<?xml version="1.0"?>
<!-- sparq-replay's 5 cm cube, 50 g. -->
<robot name="sparq_cube">
  <link name="cube">
    <contact><lateral_friction value="1.0"/><rolling_friction value="0.001"/></contact>
    <inertial>
      <mass value="0.05"/>
      <inertia ixx="2.1e-5" ixy="0" ixz="0" iyy="2.1e-5" iyz="0" izz="2.1e-5"/>
    </inertial>
    <visual>
      <geometry><box size="0.05 0.05 0.05"/></geometry>
      <material name="red"><color rgba="0.85 0.2 0.2 1"/></material>
    </visual>
    <collision>
      <geometry><box size="0.05 0.05 0.05"/></geometry>
    </collision>
  </link>
</robot>
