<?xml version="1.0"?>
<robot name="girona500_vgripper_ft">
  <material name="yellow"><color rgba="0.95 0.75 0.1 1"/></material>
  <material name="grey"><color rgba="0.45 0.45 0.5 1"/></material>
  <material name="dark"><color rgba="0.15 0.15 0.18 1"/></material>
  <material name="red"><color rgba="0.8 0.15 0.1 1"/></material>
  <link name="vehicle">
    <inertial><origin xyz="0 0 0"/><mass value="140.0"/><inertia ixx="23.3333" ixy="0" ixz="0" iyy="37.9167" iyz="0" izz="37.9167"/></inertial>
    <visual><origin xyz="0 0.3 0.3" rpy="0 1.5708 0"/><geometry><cylinder radius="0.16" length="1.5"/></geometry><material name="yellow"/></visual>
    <visual><origin xyz="0 -0.3 0.3" rpy="0 1.5708 0"/><geometry><cylinder radius="0.16" length="1.5"/></geometry><material name="yellow"/></visual>
    <visual><origin xyz="0 0 -0.3" rpy="0 1.5708 0"/><geometry><cylinder radius="0.16" length="1.5"/></geometry><material name="grey"/></visual>
    <visual><origin xyz="0 0 0.0" rpy="0 0 0"/><geometry><box size="0.9 0.7 0.08"/></geometry><material name="dark"/></visual>
    <visual><origin xyz="0.45 0 0" rpy="0 0 0"/><geometry><box size="0.08 0.08 0.7"/></geometry><material name="dark"/></visual>
    <visual><origin xyz="-0.45 0 0" rpy="0 0 0"/><geometry><box size="0.08 0.08 0.7"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="1.5 1.0 1.0"/></geometry></collision>
  </link>
  <link name="slew_link">
    <inertial><origin xyz="0.05 0 0"/><mass value="0.4"/><inertia ixx="0.000426667" ixy="0" ixz="0" iyy="0.000546667" iyz="0" izz="0.000546667"/></inertial>
    <visual><origin xyz="0.05 0 0" rpy="0 0 0"/><geometry><box size="0.1 0.07 0.07"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0.05 0 0" rpy="0 0 0"/><geometry><box size="0.1 0.07 0.07"/></geometry></collision>
  </link>
  <joint name="slew" type="revolute">
    <parent link="vehicle"/><child link="slew_link"/>
    <origin xyz="0.80 0 -0.30" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.2" upper="1.2" effort="60.0" velocity="0.6"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="elevation_link">
    <inertial><origin xyz="0.175 0 0"/><mass value="0.4"/><inertia ixx="0.000426667" ixy="0" ixz="0" iyy="0.00429667" iyz="0" izz="0.00429667"/></inertial>
    <visual><origin xyz="0.175 0 0" rpy="0 0 0"/><geometry><box size="0.35 0.07 0.07"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0.175 0 0" rpy="0 0 0"/><geometry><box size="0.35 0.07 0.07"/></geometry></collision>
  </link>
  <joint name="elevation" type="revolute">
    <parent link="slew_link"/><child link="elevation_link"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.8" upper="1.3" effort="60.0" velocity="0.6"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="elbow_link">
    <inertial><origin xyz="0.15 0 0"/><mass value="0.4"/><inertia ixx="0.000426667" ixy="0" ixz="0" iyy="0.00321333" iyz="0" izz="0.00321333"/></inertial>
    <visual><origin xyz="0.15 0 0" rpy="0 0 0"/><geometry><box size="0.3 0.07 0.07"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0.15 0 0" rpy="0 0 0"/><geometry><box size="0.3 0.07 0.07"/></geometry></collision>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="elevation_link"/><child link="elbow_link"/>
    <origin xyz="0.35 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.8" upper="1.3" effort="60.0" velocity="0.6"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="roll_link">
    <inertial><origin xyz="0.03 0 0"/><mass value="0.4"/><inertia ixx="0.000426667" ixy="0" ixz="0" iyy="0.000333333" iyz="0" izz="0.000333333"/></inertial>
    <visual><origin xyz="0.03 0 0" rpy="0 0 0"/><geometry><box size="0.06 0.07 0.07"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0.03 0 0" rpy="0 0 0"/><geometry><box size="0.06 0.07 0.07"/></geometry></collision>
  </link>
  <joint name="roll" type="revolute">
    <parent link="elbow_link"/><child link="roll_link"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.1" upper="3.1" effort="60.0" velocity="1.2"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="tool">
    <inertial><origin xyz="0.06 0 0"/><mass value="0.08"/><inertia ixx="0.000133333" ixy="0" ixz="0" iyy="0.000162667" iyz="0" izz="0.000162667"/></inertial>
    <visual><origin xyz="0.02 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.04" length="0.04"/></geometry><material name="red"/></visual>
    <visual><origin xyz="0.03 0 0.06" rpy="0 0 0"/><geometry><box size="0.04 0.03 0.03"/></geometry><material name="dark"/></visual>
    <visual><origin xyz="0.0980 0.0221 0" rpy="0 0 0.6100"/><geometry><box size="0.06 0.012 0.05"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0.0980 0.0221 0" rpy="0 0 0.6100"/><geometry><box size="0.06 0.012 0.05"/></geometry></collision>
    <visual><origin xyz="0.0980 -0.0221 0" rpy="0 0 -0.6100"/><geometry><box size="0.06 0.012 0.05"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0.0980 -0.0221 0" rpy="0 0 -0.6100"/><geometry><box size="0.06 0.012 0.05"/></geometry></collision>
  </link>
  <joint name="ft_sensor" type="fixed">
    <parent link="roll_link"/><child link="tool"/>
    <origin xyz="0.06 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool_tip">
    <inertial><origin xyz="0 0 0"/><mass value="0.01"/><inertia ixx="1e-06" ixy="0" ixz="0" iyy="1e-06" iyz="0" izz="1e-06"/></inertial>
  </link>
  <joint name="tool_tip_joint" type="fixed">
    <parent link="tool"/><child link="tool_tip"/>
    <origin xyz="0.0918 0 0" rpy="0 0 0"/>
  </joint>
</robot>
