<?xml version="1.0"?>
<robot name="valve_panel">
  <material name="yellow"><color rgba="0.95 0.75 0.1 1"/></material>
  <material name="grey"><color rgba="0.45 0.45 0.5 1"/></material>
  <material name="dark"><color rgba="0.15 0.15 0.18 1"/></material>
  <material name="red"><color rgba="0.8 0.15 0.1 1"/></material>
  <link name="panel">
    <inertial><origin xyz="0 0 0"/><mass value="0.0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
    <visual><origin xyz="0.025 0 0.1" rpy="0 0 0"/><geometry><box size="0.05 1.2 0.8"/></geometry><material name="yellow"/></visual>
    <collision><origin xyz="0.025 0 0.1" rpy="0 0 0"/><geometry><box size="0.05 1.2 0.8"/></geometry></collision>
    <visual><origin xyz="0.07 0.58 -0.3" rpy="0 0 0"/><geometry><box size="0.04 0.06 1.6"/></geometry><material name="grey"/></visual>
    <visual><origin xyz="0.07 -0.58 -0.3" rpy="0 0 0"/><geometry><box size="0.04 0.06 1.6"/></geometry><material name="grey"/></visual>
  </link>
  <link name="valve0">
    <inertial><origin xyz="-0.05 0 0"/><mass value="0.5"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
    <visual><origin xyz="-0.05 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.012" length="0.1"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="-0.05 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.012" length="0.1"/></geometry></collision>
    <visual><origin xyz="-0.1 0 0" rpy="0 0 0"/><geometry><box size="0.025 0.025 0.16"/></geometry><material name="red"/></visual>
    <collision><origin xyz="-0.1 0 0" rpy="0 0 0"/><geometry><box size="0.025 0.025 0.16"/></geometry></collision>
    <visual><origin xyz="-0.005 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.05" length="0.01"/></geometry><material name="dark"/></visual>
  </link>
  <joint name="valve0_joint" type="revolute">
    <parent link="panel"/><child link="valve0"/>
    <origin xyz="0 0.36 0.15" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0.0" upper="1.6208" effort="20.0" velocity="2.0"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="valve1">
    <inertial><origin xyz="-0.05 0 0"/><mass value="0.5"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
    <visual><origin xyz="-0.05 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.012" length="0.1"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="-0.05 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.012" length="0.1"/></geometry></collision>
    <visual><origin xyz="-0.1 0 0" rpy="0 0 0"/><geometry><box size="0.025 0.025 0.16"/></geometry><material name="red"/></visual>
    <collision><origin xyz="-0.1 0 0" rpy="0 0 0"/><geometry><box size="0.025 0.025 0.16"/></geometry></collision>
    <visual><origin xyz="-0.005 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.05" length="0.01"/></geometry><material name="dark"/></visual>
  </link>
  <joint name="valve1_joint" type="revolute">
    <parent link="panel"/><child link="valve1"/>
    <origin xyz="0 0.12 0.15" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0.0" upper="1.6208" effort="20.0" velocity="2.0"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="valve2">
    <inertial><origin xyz="-0.05 0 0"/><mass value="0.5"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
    <visual><origin xyz="-0.05 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.012" length="0.1"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="-0.05 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.012" length="0.1"/></geometry></collision>
    <visual><origin xyz="-0.1 0 0" rpy="0 0 0"/><geometry><box size="0.025 0.025 0.16"/></geometry><material name="red"/></visual>
    <collision><origin xyz="-0.1 0 0" rpy="0 0 0"/><geometry><box size="0.025 0.025 0.16"/></geometry></collision>
    <visual><origin xyz="-0.005 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.05" length="0.01"/></geometry><material name="dark"/></visual>
  </link>
  <joint name="valve2_joint" type="revolute">
    <parent link="panel"/><child link="valve2"/>
    <origin xyz="0 -0.12 0.15" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0.0" upper="1.6208" effort="20.0" velocity="2.0"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="valve3">
    <inertial><origin xyz="-0.05 0 0"/><mass value="0.5"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
    <visual><origin xyz="-0.05 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.012" length="0.1"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="-0.05 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.012" length="0.1"/></geometry></collision>
    <visual><origin xyz="-0.1 0 0" rpy="0 0 0"/><geometry><box size="0.025 0.025 0.16"/></geometry><material name="red"/></visual>
    <collision><origin xyz="-0.1 0 0" rpy="0 0 0"/><geometry><box size="0.025 0.025 0.16"/></geometry></collision>
    <visual><origin xyz="-0.005 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.05" length="0.01"/></geometry><material name="dark"/></visual>
  </link>
  <joint name="valve3_joint" type="revolute">
    <parent link="panel"/><child link="valve3"/>
    <origin xyz="0 -0.36 0.15" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0.0" upper="1.6208" effort="20.0" velocity="2.0"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
</robot>
