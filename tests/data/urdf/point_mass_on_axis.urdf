<?xml version="1.0"?>
<!-- Real inertias, except that l3 is a point mass on the axis of j3: nothing opposes j3's motion. -->
<robot name="pointmass">
  <link name="base">
    <inertial><mass value="3"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
  </link>
  <link name="l1">
    <inertial>
      <origin xyz="0.05 0.01 0.1" rpy="0.1 0.2 0.3"/><mass value="2"/>
      <inertia ixx="0.011" ixy="0.001" ixz="0" iyy="0.012" iyz="0.0005" izz="0.009"/>
    </inertial>
  </link>
  <link name="l2">
    <inertial>
      <origin xyz="0.02 -0.03 0.05"/><mass value="1"/>
      <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.005" iyz="0" izz="0.003"/>
    </inertial>
  </link>
  <link name="l3">
    <inertial>
      <origin xyz="0 0.3 0"/><mass value="0.5"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <link name="tool"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="10" velocity="1"/>
  </joint>
  <joint name="j2" type="prismatic">
    <parent link="l1"/><child link="l2"/>
    <origin xyz="0.1 0 0.2" rpy="0.3 0 0"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="0.5" effort="50" velocity="0.2"/>
  </joint>
  <joint name="j3" type="revolute">
    <parent link="l2"/><child link="l3"/>
    <origin xyz="0 0.1 0.1"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="10" velocity="1"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="l3"/><child link="tool"/>
    <origin xyz="0.2 0 0.05" rpy="0 0.2 0"/>
  </joint>
</robot>
