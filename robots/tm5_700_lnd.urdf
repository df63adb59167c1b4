<?xml version="1.0"?>
<!--
  TM5-700 arm + instrument adapter + da Vinci EndoWrist Large Needle Driver (LND 400006, 8 mm).
  The one robot description of suturecli: Pinocchio, PyBullet, the planner and the emulator all load
  this file (robots/README.md gives the source of every number).
  Joints q1..q8: joint_1..joint_6 (TM5-700), wrist_pitch, wrist_yaw.
  Frames: flange (TM tool flange), instrument_base (P, start of the shaft on the flange axis),
  shaft_end (P_tool, wrist-pitch axis), jaw_tip.
  Collision shapes: the arm's are the bounding boxes (base: cylinder) of Techman's own collision meshes in each
  link frame, the instrument's its adapter box, 8 mm shaft and wrist; pairs allowed to touch: <disable_collisions> at the end.
-->
<robot name="tm5_700_lnd">
  <material name="tm_white"><color rgba="0.92 0.92 0.92 1"/></material>
  <material name="tm_grey"><color rgba="0.35 0.37 0.40 1"/></material>
  <material name="steel"><color rgba="0.70 0.72 0.75 1"/></material>
  <material name="adapter_blue"><color rgba="0.20 0.35 0.65 1"/></material>

  <!-- ===================== TM5-700 (tmr_ros2 nominal URDF numbers) ===================== -->
  <link name="link_0">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.00110833" ixy="0" ixz="0" iyy="0.00110833" iyz="0" izz="0.0018"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0726" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.1452"/></geometry>
      <material name="tm_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0335" rpy="0 0 0"/>
      <geometry><cylinder radius="0.089" length="0.067"/></geometry>
    </collision>
  </link>

  <joint name="joint_1" type="revolute">
    <parent link="link_0"/>
    <child link="link_1"/>
    <origin xyz="0 0 0.1452" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.71238898038469" upper="4.71238898038469" velocity="3.141592653589793" effort="157"/>
  </joint>
  <link name="link_1">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="4.032"/>
      <inertia ixx="0.008800119" ixy="0" ixz="0" iyy="0.011548982" iyz="0" izz="0.011970081"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.065" length="0.16"/></geometry>
      <material name="tm_white"/>
    </visual>
    <collision>
      <origin xyz="0 -0.0055 0.004" rpy="0 0 0"/>
      <geometry><box size="0.130 0.141 0.152"/></geometry>
    </collision>
  </link>

  <joint name="joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 -1.5707963267948966 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="3.141592653589793" effort="157"/>
  </joint>
  <link name="link_2">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="8.567"/>
      <inertia ixx="0.023552072" ixy="0" ixz="0" iyy="0.19825197" iyz="0" izz="0.20459254"/>
    </inertial>
    <visual>
      <origin xyz="0.1645 0 -0.06" rpy="0 0 0"/>
      <geometry><box size="0.40 0.09 0.09"/></geometry>
      <material name="tm_white"/>
    </visual>
    <collision>
      <origin xyz="0.005 0 -0.1456" rpy="0 0 0"/>
      <geometry><box size="0.131 0.123 0.163"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.165 0 -0.146" rpy="0 0 0"/>
      <geometry><box size="0.190 0.120 0.119"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.3255 0 -0.1446" rpy="0 0 0"/>
      <geometry><box size="0.131 0.122 0.161"/></geometry>
    </collision>
  </link>

  <joint name="joint_3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0.329 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.705260340591211" upper="2.705260340591211" velocity="3.141592653589793" effort="157"/>
  </joint>
  <link name="link_3">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="2.273"/>
      <inertia ixx="0.003380181" ixy="0" ixz="0" iyy="0.033829144" iyz="0" izz="0.034328203"/>
    </inertial>
    <visual>
      <origin xyz="0.15575 0 0.0" rpy="0 0 0"/>
      <geometry><box size="0.36 0.07 0.07"/></geometry>
      <material name="tm_white"/>
    </visual>
    <collision>
      <origin xyz="0.0055 0.002 -0.02" rpy="0 0 0"/>
      <geometry><box size="0.129 0.122 0.094"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.175 0.0005 -0.016" rpy="0 0 0"/>
      <geometry><box size="0.210 0.090 0.118"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.3185 0.0002 -0.0157" rpy="0 0 0"/>
      <geometry><box size="0.077 0.091 0.119"/></geometry>
    </collision>
  </link>

  <joint name="joint_4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0.3115 0 -0.1223" rpy="0 0 1.5707963267948966"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="3.9269908169872414" effort="43"/>
  </joint>
  <link name="link_4">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.576"/>
      <inertia ixx="0.002058405" ixy="0" ixz="0" iyy="0.002563079" iyz="0" izz="0.00264321"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.06" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.12"/></geometry>
      <material name="tm_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0.003 0.002" rpy="0 0 0"/>
      <geometry><box size="0.098 0.114 0.102"/></geometry>
    </collision>
  </link>

  <joint name="joint_5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0 -0.106 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="3.9269908169872414" effort="43"/>
  </joint>
  <link name="link_5">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.576"/>
      <inertia ixx="0.002058405" ixy="0" ixz="0" iyy="0.002563079" iyz="0" izz="0.00264321"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.10"/></geometry>
      <material name="tm_white"/>
    </visual>
    <collision>
      <origin xyz="0 0.0005 -0.0025" rpy="0 0 0"/>
      <geometry><box size="0.092 0.119 0.095"/></geometry>
    </collision>
  </link>

  <joint name="joint_6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0 -0.11315 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.71238898038469" upper="4.71238898038469" velocity="3.9269908169872414" effort="43"/>
  </joint>
  <link name="link_6">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.65"/>
      <inertia ixx="0.000774544" ixy="0" ixz="0" iyy="0.001383811" iyz="0" izz="0.001559496"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.04"/></geometry>
      <material name="tm_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0.0305 -0.006" rpy="0 0 0"/>
      <geometry><box size="0.088 0.149 0.118"/></geometry>
    </collision>
  </link>

  <!-- ============ Instrument adapter, EndoWrist housing and disc servos (assumed, see README) ============ -->
  <joint name="flange_joint" type="fixed">
    <parent link="link_6"/>
    <child link="flange"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="flange">
    <!-- adapter plate 0.25 kg + four disc servos 4 x 0.082 kg + LND housing 0.22 kg, lumped -->
    <inertial>
      <origin xyz="0 0.015 0.055" rpy="0 0 0"/>
      <mass value="0.80"/>
      <inertia ixx="0.0018" ixy="0" ixz="0" iyy="0.0018" iyz="0" izz="0.0012"/>
    </inertial>
    <visual>
      <origin xyz="0 0.015 0.06" rpy="0 0 0"/>
      <geometry><box size="0.08 0.11 0.12"/></geometry>
      <material name="adapter_blue"/>
    </visual>
    <collision>
      <origin xyz="0 0.015 0.06" rpy="0 0 0"/>
      <geometry><box size="0.08 0.11 0.12"/></geometry>
    </collision>
  </link>

  <joint name="adapter_joint" type="fixed">
    <parent link="flange"/>
    <child link="instrument_base"/>
    <origin xyz="0 0 0.12" rpy="0 0 0"/>
  </joint>
  <link name="instrument_base">
    <!-- 8 mm stainless/composite shaft, 0.4162 m, 0.060 kg; thin tube: izz = m r^2, ixx = m L^2 / 12 -->
    <inertial>
      <origin xyz="0 0 0.2081" rpy="0 0 0"/>
      <mass value="0.060"/>
      <inertia ixx="0.000866" ixy="0" ixz="0" iyy="0.000866" iyz="0" izz="0.00000096"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.2081" rpy="0 0 0"/>
      <geometry><cylinder radius="0.004" length="0.4162"/></geometry>
      <material name="steel"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.2081" rpy="0 0 0"/>
      <geometry><cylinder radius="0.004" length="0.4162"/></geometry>
    </collision>
  </link>

  <joint name="shaft_joint" type="fixed">
    <parent link="instrument_base"/>
    <child link="shaft_end"/>
    <origin xyz="0 0 0.4162" rpy="0 0 0"/>
  </joint>
  <link name="shaft_end">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.0001"/>
      <inertia ixx="1e-9" ixy="0" ixz="0" iyy="1e-9" iyz="0" izz="1e-9"/>
    </inertial>
  </link>

  <!-- ===================== EndoWrist wrist (dVRK LND 400006 numbers) ===================== -->
  <!-- R_6'^8 = Rz(q6) Rx(-q7) Ry(q8): the paper's Rz(q6) Rx(alpha7 - q7) Rz(q8) Rx(alpha8), alpha7 = -pi/2,
       alpha8 = pi/2 (docs/method.md "2. Planning a throw"). The link inertias include the disc drives' reflected inertia. -->
  <joint name="wrist_pitch" type="revolute">
    <parent link="shaft_end"/>
    <child link="wrist_pitch_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-1.3962634015954636" upper="1.3962634015954636" velocity="3.0" effort="0.25"/>
  </joint>
  <link name="wrist_pitch_link">
    <inertial>
      <origin xyz="0 0 0.0045" rpy="0 0 0"/>
      <mass value="0.002"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.0005"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0045" rpy="0 0 0"/>
      <geometry><cylinder radius="0.004" length="0.009"/></geometry>
      <material name="tm_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0045" rpy="0 0 0"/>
      <geometry><cylinder radius="0.004" length="0.009"/></geometry>
    </collision>
  </link>

  <joint name="wrist_yaw" type="revolute">
    <parent link="wrist_pitch_link"/>
    <child link="jaw_link"/>
    <origin xyz="0 0 0.0091" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.3962634015954636" upper="1.3962634015954636" velocity="3.0" effort="0.20"/>
  </joint>
  <link name="jaw_link">
    <inertial>
      <origin xyz="0 0 0.005" rpy="0 0 0"/>
      <mass value="0.003"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.0005"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0051" rpy="0 0 0"/>
      <geometry><box size="0.0015 0.004 0.0102"/></geometry>
      <material name="steel"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0051" rpy="0 0 0"/>
      <geometry><box size="0.0015 0.004 0.0102"/></geometry>
    </collision>
  </link>

  <joint name="jaw_tip_joint" type="fixed">
    <parent link="jaw_link"/>
    <child link="jaw_tip"/>
    <origin xyz="0 0 0.0102" rpy="0 0 0"/>
  </joint>
  <link name="jaw_tip">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.0001"/>
      <inertia ixx="1e-9" ixy="0" ixz="0" iyy="1e-9" iyz="0" izz="1e-9"/>
    </inertial>
  </link>

  <!-- ===================== Pairs of links allowed to touch ===================== -->
  <!-- Never checked for self-collision (MoveIt's SRDF <disable_collisions>, kept in this one file so every
       copy of the robot carries it; URDF readers skip the element). Every other pair of links, and every
       link against the table, the patient and the obstacles of a task, is checked (robots/README.md). -->
  <!-- TM5-700 arm: Techman's own list (tmr_ros2 tm_moveit_config_tm5-700/config/tm5-700.srdf) -->
  <disable_collisions link1="link_0" link2="link_1" reason="Adjacent"/>
  <disable_collisions link1="link_0" link2="link_2" reason="Never"/>
  <disable_collisions link1="link_1" link2="link_2" reason="Adjacent"/>
  <disable_collisions link1="link_2" link2="link_3" reason="Adjacent"/>
  <disable_collisions link1="link_3" link2="link_4" reason="Adjacent"/>
  <disable_collisions link1="link_4" link2="link_5" reason="Adjacent"/>
  <disable_collisions link1="link_5" link2="link_6" reason="Adjacent"/>
  <!-- Wrist modules two apart: the bounding boxes of their housings (the URDF's collision shapes) stay within
       10 mm (link_3, link_5) and 8 mm (link_4, link_6) of each other at every pose (3000 random poses within
       the limits; robots/README.md), so a check would always fire; Techman's meshes of them never meet -->
  <disable_collisions link1="link_3" link2="link_5" reason="Never"/>
  <disable_collisions link1="link_4" link2="link_6" reason="Never"/>
  <!-- adapter and instrument: each joined to the next; the wrist's own travel keeps the jaw off the shaft -->
  <disable_collisions link1="link_6" link2="flange" reason="Adjacent"/>
  <disable_collisions link1="flange" link2="instrument_base" reason="Adjacent"/>
  <disable_collisions link1="instrument_base" link2="wrist_pitch_link" reason="Adjacent"/>
  <disable_collisions link1="wrist_pitch_link" link2="jaw_link" reason="Adjacent"/>
  <disable_collisions link1="instrument_base" link2="jaw_link" reason="Never"/>
</robot>
