<?xml version="1.0"?>
<!-- Written by models/duckbill-planter.py: edit that script, not this file.
     Duckbill (hanging-cup) rotary planter. Frames: x forward (travel),
     y across (rotor axis), z up; the frame link's origin is on the rotor axis.
     Cups: 6 at R = 0.286 m, mount angle 60 deg * k (cup 0 in front of the axis at rotor
     angle 0, the lowest point at 90 deg). Hanger joints mimic the rotor with multiplier -1
     so the cups translate without turning. Jaws hinge across the travel direction at the
     bottom of the cup tube; closed, they meet 0.2361895 m below the pivot (the cup tip).
     Positive joint positions open a front jaw; its rear twin mimics it with -1.
     Collision walls and jaws are solid and 4 mm thick, at least a particle's
     diameter (r = 1-2 mm): a particle meets a face long before it could reach the far one,
     and one that got inside is pushed back out through the nearer face. -->
<robot name="duckbill_planter">
  <link name="world"/>

  <link name="frame">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="40"/>
      <inertia ixx="1.5" ixy="0" ixz="0" iyy="2.43333333" iyz="0" izz="3.33333333"/>
    </inertial>
  </link>
  <joint name="carriage" type="prismatic">
    <parent link="world"/>
    <child link="frame"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-50" upper="50" effort="5000" velocity="5"/>
  </joint>

  <link name="rotor">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="5"/>
      <inertia ixx="0.115742667" ixy="0" ixz="0" iyy="0.19812" iyz="0" izz="0.115742667"/>
    </inertial>
    <collision name="disc_left">
      <origin xyz="0 0.06 0" rpy="1.57079633 0 0"/>
      <geometry><cylinder radius="0.3" length="0.008"/></geometry>
    </collision>
    <collision name="disc_right">
      <origin xyz="0 -0.06 0" rpy="1.57079633 0 0"/>
      <geometry><cylinder radius="0.3" length="0.008"/></geometry>
    </collision>
    <collision name="shaft">
      <origin xyz="0 0 0" rpy="1.57079633 0 0"/>
      <geometry><cylinder radius="0.02" length="0.128"/></geometry>
    </collision>
  </link>
  <joint name="rotor" type="continuous">
    <parent link="frame"/>
    <child link="rotor"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="500" velocity="10"/>
  </joint>

  <!-- cup 0: mounted at 0 deg -->
  <link name="cup0">
    <inertial>
      <origin xyz="0 0 -0.065" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0008055" ixy="0" ixz="0" iyy="0.0008055" iyz="0" izz="0.000602666667"/>
    </inertial>
    <collision name="wall_front">
      <origin xyz="0.03 0 -0.065" rpy="0 0 0"/>
      <geometry><box size="0.004 0.064 0.11"/></geometry>
    </collision>
    <collision name="wall_rear">
      <origin xyz="-0.03 0 -0.065" rpy="0 0 0"/>
      <geometry><box size="0.004 0.064 0.11"/></geometry>
    </collision>
    <collision name="wall_left">
      <origin xyz="0 0.03 -0.065" rpy="0 0 0"/>
      <geometry><box size="0.056 0.004 0.11"/></geometry>
    </collision>
    <collision name="wall_right">
      <origin xyz="0 -0.03 -0.065" rpy="0 0 0"/>
      <geometry><box size="0.056 0.004 0.11"/></geometry>
    </collision>
  </link>
  <joint name="cup0_hanger" type="continuous">
    <parent link="rotor"/>
    <child link="cup0"/>
    <origin xyz="0.286 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="50" velocity="10"/>
    <mimic joint="rotor" multiplier="-1" offset="0"/>
  </joint>
  <link name="cup0_tip"/>
  <joint name="cup0_tip" type="fixed">
    <parent link="cup0"/>
    <child link="cup0_tip"/>
    <origin xyz="0 0 -0.2361895" rpy="0 0 0"/>
  </joint>
  <link name="cup0_jaw_front">
    <inertial>
      <origin xyz="-0.0152289308 0 -0.0523933535" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.000321775311" ixy="0" ixz="-4.00422778e-05" iyy="0.00023422201" iyz="0" izz="0.000118907981"/>
    </inertial>
    <collision name="plate">
      <origin xyz="-0.0130635083 0 -0.0585947502" rpy="0 -2.8889124 0"/>
      <geometry><box size="0.004 0.064 0.12"/></geometry>
    </collision>
    <collision name="cheek_left">
      <origin xyz="0 0.03 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/jaw-cheek.stl" scale="1 1 1"/></geometry>
    </collision>
    <collision name="cheek_right">
      <origin xyz="0 -0.03 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/jaw-cheek.stl" scale="1 1 1"/></geometry>
    </collision>
  </link>
  <joint name="cup0_jaw_front" type="revolute">
    <parent link="cup0"/>
    <child link="cup0_jaw_front"/>
    <origin xyz="0.03 0 -0.12" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.35" effort="20" velocity="10"/>
  </joint>
  <link name="cup0_jaw_rear">
    <inertial>
      <origin xyz="0.0152289308 0 -0.0523933535" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.000321775311" ixy="0" ixz="4.00422778e-05" iyy="0.00023422201" iyz="0" izz="0.000118907981"/>
    </inertial>
    <collision name="plate">
      <origin xyz="0.0130635083 0 -0.0585947502" rpy="0 2.8889124 0"/>
      <geometry><box size="0.004 0.064 0.12"/></geometry>
    </collision>
    <collision name="cheek_left">
      <origin xyz="0 0.03 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/jaw-cheek.stl" scale="-1 1 1"/></geometry>
    </collision>
    <collision name="cheek_right">
      <origin xyz="0 -0.03 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/jaw-cheek.stl" scale="-1 1 1"/></geometry>
    </collision>
  </link>
  <joint name="cup0_jaw_rear" type="revolute">
    <parent link="cup0"/>
    <child link="cup0_jaw_rear"/>
    <origin xyz="-0.03 0 -0.12" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.35" upper="0" effort="20" velocity="10"/>
    <mimic joint="cup0_jaw_front" multiplier="-1" offset="0"/>
  </joint>

  <!-- cup 1: mounted at 60 deg -->
  <link name="cup1">
    <inertial>
      <origin xyz="0 0 -0.065" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0008055" ixy="0" ixz="0" iyy="0.0008055" iyz="0" izz="0.000602666667"/>
    </inertial>
    <collision name="wall_front">
      <origin xyz="0.03 0 -0.065" rpy="0 0 0"/>
      <geometry><box size="0.004 0.064 0.11"/></geometry>
    </collision>
    <collision name="wall_rear">
      <origin xyz="-0.03 0 -0.065" rpy="0 0 0"/>
      <geometry><box size="0.004 0.064 0.11"/></geometry>
    </collision>
    <collision name="wall_left">
      <origin xyz="0 0.03 -0.065" rpy="0 0 0"/>
      <geometry><box size="0.056 0.004 0.11"/></geometry>
    </collision>
    <collision name="wall_right">
      <origin xyz="0 -0.03 -0.065" rpy="0 0 0"/>
      <geometry><box size="0.056 0.004 0.11"/></geometry>
    </collision>
  </link>
  <joint name="cup1_hanger" type="continuous">
    <parent link="rotor"/>
    <child link="cup1"/>
    <origin xyz="0.143 0 -0.247683265" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="50" velocity="10"/>
    <mimic joint="rotor" multiplier="-1" offset="0"/>
  </joint>
  <link name="cup1_tip"/>
  <joint name="cup1_tip" type="fixed">
    <parent link="cup1"/>
    <child link="cup1_tip"/>
    <origin xyz="0 0 -0.2361895" rpy="0 0 0"/>
  </joint>
  <link name="cup1_jaw_front">
    <inertial>
      <origin xyz="-0.0152289308 0 -0.0523933535" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.000321775311" ixy="0" ixz="-4.00422778e-05" iyy="0.00023422201" iyz="0" izz="0.000118907981"/>
    </inertial>
    <collision name="plate">
      <origin xyz="-0.0130635083 0 -0.0585947502" rpy="0 -2.8889124 0"/>
      <geometry><box size="0.004 0.064 0.12"/></geometry>
    </collision>
    <collision name="cheek_left">
      <origin xyz="0 0.03 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/jaw-cheek.stl" scale="1 1 1"/></geometry>
    </collision>
    <collision name="cheek_right">
      <origin xyz="0 -0.03 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/jaw-cheek.stl" scale="1 1 1"/></geometry>
    </collision>
  </link>
  <joint name="cup1_jaw_front" type="revolute">
    <parent link="cup1"/>
    <child link="cup1_jaw_front"/>
    <origin xyz="0.03 0 -0.12" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.35" effort="20" velocity="10"/>
  </joint>
  <link name="cup1_jaw_rear">
    <inertial>
      <origin xyz="0.0152289308 0 -0.0523933535" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.000321775311" ixy="0" ixz="4.00422778e-05" iyy="0.00023422201" iyz="0" izz="0.000118907981"/>
    </inertial>
    <collision name="plate">
      <origin xyz="0.0130635083 0 -0.0585947502" rpy="0 2.8889124 0"/>
      <geometry><box size="0.004 0.064 0.12"/></geometry>
    </collision>
    <collision name="cheek_left">
      <origin xyz="0 0.03 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/jaw-cheek.stl" scale="-1 1 1"/></geometry>
    </collision>
    <collision name="cheek_right">
      <origin xyz="0 -0.03 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/jaw-cheek.stl" scale="-1 1 1"/></geometry>
    </collision>
  </link>
  <joint name="cup1_jaw_rear" type="revolute">
    <parent link="cup1"/>
    <child link="cup1_jaw_rear"/>
    <origin xyz="-0.03 0 -0.12" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.35" upper="0" effort="20" velocity="10"/>
    <mimic joint="cup1_jaw_front" multiplier="-1" offset="0"/>
  </joint>

  <!-- cup 2: mounted at 120 deg -->
  <link name="cup2">
    <inertial>
      <origin xyz="0 0 -0.065" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0008055" ixy="0" ixz="0" iyy="0.0008055" iyz="0" izz="0.000602666667"/>
    </inertial>
    <collision name="wall_front">
      <origin xyz="0.03 0 -0.065" rpy="0 0 0"/>
      <geometry><box size="0.004 0.064 0.11"/></geometry>
    </collision>
    <collision name="wall_rear">
      <origin xyz="-0.03 0 -0.065" rpy="0 0 0"/>
      <geometry><box size="0.004 0.064 0.11"/></geometry>
    </collision>
    <collision name="wall_left">
      <origin xyz="0 0.03 -0.065" rpy="0 0 0"/>
      <geometry><box size="0.056 0.004 0.11"/></geometry>
    </collision>
    <collision name="wall_right">
      <origin xyz="0 -0.03 -0.065" rpy="0 0 0"/>
      <geometry><box size="0.056 0.004 0.11"/></geometry>
    </collision>
  </link>
  <joint name="cup2_hanger" type="continuous">
    <parent link="rotor"/>
    <child link="cup2"/>
    <origin xyz="-0.143 0 -0.247683265" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="50" velocity="10"/>
    <mimic joint="rotor" multiplier="-1" offset="0"/>
  </joint>
  <link name="cup2_tip"/>
  <joint name="cup2_tip" type="fixed">
    <parent link="cup2"/>
    <child link="cup2_tip"/>
    <origin xyz="0 0 -0.2361895" rpy="0 0 0"/>
  </joint>
  <link name="cup2_jaw_front">
    <inertial>
      <origin xyz="-0.0152289308 0 -0.0523933535" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.000321775311" ixy="0" ixz="-4.00422778e-05" iyy="0.00023422201" iyz="0" izz="0.000118907981"/>
    </inertial>
    <collision name="plate">
      <origin xyz="-0.0130635083 0 -0.0585947502" rpy="0 -2.8889124 0"/>
      <geometry><box size="0.004 0.064 0.12"/></geometry>
    </collision>
    <collision name="cheek_left">
      <origin xyz="0 0.03 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/jaw-cheek.stl" scale="1 1 1"/></geometry>
    </collision>
    <collision name="cheek_right">
      <origin xyz="0 -0.03 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/jaw-cheek.stl" scale="1 1 1"/></geometry>
    </collision>
  </link>
  <joint name="cup2_jaw_front" type="revolute">
    <parent link="cup2"/>
    <child link="cup2_jaw_front"/>
    <origin xyz="0.03 0 -0.12" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.35" effort="20" velocity="10"/>
  </joint>
  <link name="cup2_jaw_rear">
    <inertial>
      <origin xyz="0.0152289308 0 -0.0523933535" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.000321775311" ixy="0" ixz="4.00422778e-05" iyy="0.00023422201" iyz="0" izz="0.000118907981"/>
    </inertial>
    <collision name="plate">
      <origin xyz="0.0130635083 0 -0.0585947502" rpy="0 2.8889124 0"/>
      <geometry><box size="0.004 0.064 0.12"/></geometry>
    </collision>
    <collision name="cheek_left">
      <origin xyz="0 0.03 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/jaw-cheek.stl" scale="-1 1 1"/></geometry>
    </collision>
    <collision name="cheek_right">
      <origin xyz="0 -0.03 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/jaw-cheek.stl" scale="-1 1 1"/></geometry>
    </collision>
  </link>
  <joint name="cup2_jaw_rear" type="revolute">
    <parent link="cup2"/>
    <child link="cup2_jaw_rear"/>
    <origin xyz="-0.03 0 -0.12" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.35" upper="0" effort="20" velocity="10"/>
    <mimic joint="cup2_jaw_front" multiplier="-1" offset="0"/>
  </joint>

  <!-- cup 3: mounted at 180 deg -->
  <link name="cup3">
    <inertial>
      <origin xyz="0 0 -0.065" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0008055" ixy="0" ixz="0" iyy="0.0008055" iyz="0" izz="0.000602666667"/>
    </inertial>
    <collision name="wall_front">
      <origin xyz="0.03 0 -0.065" rpy="0 0 0"/>
      <geometry><box size="0.004 0.064 0.11"/></geometry>
    </collision>
    <collision name="wall_rear">
      <origin xyz="-0.03 0 -0.065" rpy="0 0 0"/>
      <geometry><box size="0.004 0.064 0.11"/></geometry>
    </collision>
    <collision name="wall_left">
      <origin xyz="0 0.03 -0.065" rpy="0 0 0"/>
      <geometry><box size="0.056 0.004 0.11"/></geometry>
    </collision>
    <collision name="wall_right">
      <origin xyz="0 -0.03 -0.065" rpy="0 0 0"/>
      <geometry><box size="0.056 0.004 0.11"/></geometry>
    </collision>
  </link>
  <joint name="cup3_hanger" type="continuous">
    <parent link="rotor"/>
    <child link="cup3"/>
    <origin xyz="-0.286 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="50" velocity="10"/>
    <mimic joint="rotor" multiplier="-1" offset="0"/>
  </joint>
  <link name="cup3_tip"/>
  <joint name="cup3_tip" type="fixed">
    <parent link="cup3"/>
    <child link="cup3_tip"/>
    <origin xyz="0 0 -0.2361895" rpy="0 0 0"/>
  </joint>
  <link name="cup3_jaw_front">
    <inertial>
      <origin xyz="-0.0152289308 0 -0.0523933535" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.000321775311" ixy="0" ixz="-4.00422778e-05" iyy="0.00023422201" iyz="0" izz="0.000118907981"/>
    </inertial>
    <collision name="plate">
      <origin xyz="-0.0130635083 0 -0.0585947502" rpy="0 -2.8889124 0"/>
      <geometry><box size="0.004 0.064 0.12"/></geometry>
    </collision>
    <collision name="cheek_left">
      <origin xyz="0 0.03 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/jaw-cheek.stl" scale="1 1 1"/></geometry>
    </collision>
    <collision name="cheek_right">
      <origin xyz="0 -0.03 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/jaw-cheek.stl" scale="1 1 1"/></geometry>
    </collision>
  </link>
  <joint name="cup3_jaw_front" type="revolute">
    <parent link="cup3"/>
    <child link="cup3_jaw_front"/>
    <origin xyz="0.03 0 -0.12" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.35" effort="20" velocity="10"/>
  </joint>
  <link name="cup3_jaw_rear">
    <inertial>
      <origin xyz="0.0152289308 0 -0.0523933535" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.000321775311" ixy="0" ixz="4.00422778e-05" iyy="0.00023422201" iyz="0" izz="0.000118907981"/>
    </inertial>
    <collision name="plate">
      <origin xyz="0.0130635083 0 -0.0585947502" rpy="0 2.8889124 0"/>
      <geometry><box size="0.004 0.064 0.12"/></geometry>
    </collision>
    <collision name="cheek_left">
      <origin xyz="0 0.03 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/jaw-cheek.stl" scale="-1 1 1"/></geometry>
    </collision>
    <collision name="cheek_right">
      <origin xyz="0 -0.03 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/jaw-cheek.stl" scale="-1 1 1"/></geometry>
    </collision>
  </link>
  <joint name="cup3_jaw_rear" type="revolute">
    <parent link="cup3"/>
    <child link="cup3_jaw_rear"/>
    <origin xyz="-0.03 0 -0.12" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.35" upper="0" effort="20" velocity="10"/>
    <mimic joint="cup3_jaw_front" multiplier="-1" offset="0"/>
  </joint>

  <!-- cup 4: mounted at 240 deg -->
  <link name="cup4">
    <inertial>
      <origin xyz="0 0 -0.065" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0008055" ixy="0" ixz="0" iyy="0.0008055" iyz="0" izz="0.000602666667"/>
    </inertial>
    <collision name="wall_front">
      <origin xyz="0.03 0 -0.065" rpy="0 0 0"/>
      <geometry><box size="0.004 0.064 0.11"/></geometry>
    </collision>
    <collision name="wall_rear">
      <origin xyz="-0.03 0 -0.065" rpy="0 0 0"/>
      <geometry><box size="0.004 0.064 0.11"/></geometry>
    </collision>
    <collision name="wall_left">
      <origin xyz="0 0.03 -0.065" rpy="0 0 0"/>
      <geometry><box size="0.056 0.004 0.11"/></geometry>
    </collision>
    <collision name="wall_right">
      <origin xyz="0 -0.03 -0.065" rpy="0 0 0"/>
      <geometry><box size="0.056 0.004 0.11"/></geometry>
    </collision>
  </link>
  <joint name="cup4_hanger" type="continuous">
    <parent link="rotor"/>
    <child link="cup4"/>
    <origin xyz="-0.143 0 0.247683265" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="50" velocity="10"/>
    <mimic joint="rotor" multiplier="-1" offset="0"/>
  </joint>
  <link name="cup4_tip"/>
  <joint name="cup4_tip" type="fixed">
    <parent link="cup4"/>
    <child link="cup4_tip"/>
    <origin xyz="0 0 -0.2361895" rpy="0 0 0"/>
  </joint>
  <link name="cup4_jaw_front">
    <inertial>
      <origin xyz="-0.0152289308 0 -0.0523933535" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.000321775311" ixy="0" ixz="-4.00422778e-05" iyy="0.00023422201" iyz="0" izz="0.000118907981"/>
    </inertial>
    <collision name="plate">
      <origin xyz="-0.0130635083 0 -0.0585947502" rpy="0 -2.8889124 0"/>
      <geometry><box size="0.004 0.064 0.12"/></geometry>
    </collision>
    <collision name="cheek_left">
      <origin xyz="0 0.03 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/jaw-cheek.stl" scale="1 1 1"/></geometry>
    </collision>
    <collision name="cheek_right">
      <origin xyz="0 -0.03 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/jaw-cheek.stl" scale="1 1 1"/></geometry>
    </collision>
  </link>
  <joint name="cup4_jaw_front" type="revolute">
    <parent link="cup4"/>
    <child link="cup4_jaw_front"/>
    <origin xyz="0.03 0 -0.12" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.35" effort="20" velocity="10"/>
  </joint>
  <link name="cup4_jaw_rear">
    <inertial>
      <origin xyz="0.0152289308 0 -0.0523933535" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.000321775311" ixy="0" ixz="4.00422778e-05" iyy="0.00023422201" iyz="0" izz="0.000118907981"/>
    </inertial>
    <collision name="plate">
      <origin xyz="0.0130635083 0 -0.0585947502" rpy="0 2.8889124 0"/>
      <geometry><box size="0.004 0.064 0.12"/></geometry>
    </collision>
    <collision name="cheek_left">
      <origin xyz="0 0.03 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/jaw-cheek.stl" scale="-1 1 1"/></geometry>
    </collision>
    <collision name="cheek_right">
      <origin xyz="0 -0.03 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/jaw-cheek.stl" scale="-1 1 1"/></geometry>
    </collision>
  </link>
  <joint name="cup4_jaw_rear" type="revolute">
    <parent link="cup4"/>
    <child link="cup4_jaw_rear"/>
    <origin xyz="-0.03 0 -0.12" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.35" upper="0" effort="20" velocity="10"/>
    <mimic joint="cup4_jaw_front" multiplier="-1" offset="0"/>
  </joint>

  <!-- cup 5: mounted at 300 deg -->
  <link name="cup5">
    <inertial>
      <origin xyz="0 0 -0.065" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0008055" ixy="0" ixz="0" iyy="0.0008055" iyz="0" izz="0.000602666667"/>
    </inertial>
    <collision name="wall_front">
      <origin xyz="0.03 0 -0.065" rpy="0 0 0"/>
      <geometry><box size="0.004 0.064 0.11"/></geometry>
    </collision>
    <collision name="wall_rear">
      <origin xyz="-0.03 0 -0.065" rpy="0 0 0"/>
      <geometry><box size="0.004 0.064 0.11"/></geometry>
    </collision>
    <collision name="wall_left">
      <origin xyz="0 0.03 -0.065" rpy="0 0 0"/>
      <geometry><box size="0.056 0.004 0.11"/></geometry>
    </collision>
    <collision name="wall_right">
      <origin xyz="0 -0.03 -0.065" rpy="0 0 0"/>
      <geometry><box size="0.056 0.004 0.11"/></geometry>
    </collision>
  </link>
  <joint name="cup5_hanger" type="continuous">
    <parent link="rotor"/>
    <child link="cup5"/>
    <origin xyz="0.143 0 0.247683265" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="50" velocity="10"/>
    <mimic joint="rotor" multiplier="-1" offset="0"/>
  </joint>
  <link name="cup5_tip"/>
  <joint name="cup5_tip" type="fixed">
    <parent link="cup5"/>
    <child link="cup5_tip"/>
    <origin xyz="0 0 -0.2361895" rpy="0 0 0"/>
  </joint>
  <link name="cup5_jaw_front">
    <inertial>
      <origin xyz="-0.0152289308 0 -0.0523933535" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.000321775311" ixy="0" ixz="-4.00422778e-05" iyy="0.00023422201" iyz="0" izz="0.000118907981"/>
    </inertial>
    <collision name="plate">
      <origin xyz="-0.0130635083 0 -0.0585947502" rpy="0 -2.8889124 0"/>
      <geometry><box size="0.004 0.064 0.12"/></geometry>
    </collision>
    <collision name="cheek_left">
      <origin xyz="0 0.03 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/jaw-cheek.stl" scale="1 1 1"/></geometry>
    </collision>
    <collision name="cheek_right">
      <origin xyz="0 -0.03 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/jaw-cheek.stl" scale="1 1 1"/></geometry>
    </collision>
  </link>
  <joint name="cup5_jaw_front" type="revolute">
    <parent link="cup5"/>
    <child link="cup5_jaw_front"/>
    <origin xyz="0.03 0 -0.12" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.35" effort="20" velocity="10"/>
  </joint>
  <link name="cup5_jaw_rear">
    <inertial>
      <origin xyz="0.0152289308 0 -0.0523933535" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.000321775311" ixy="0" ixz="4.00422778e-05" iyy="0.00023422201" iyz="0" izz="0.000118907981"/>
    </inertial>
    <collision name="plate">
      <origin xyz="0.0130635083 0 -0.0585947502" rpy="0 2.8889124 0"/>
      <geometry><box size="0.004 0.064 0.12"/></geometry>
    </collision>
    <collision name="cheek_left">
      <origin xyz="0 0.03 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/jaw-cheek.stl" scale="-1 1 1"/></geometry>
    </collision>
    <collision name="cheek_right">
      <origin xyz="0 -0.03 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/jaw-cheek.stl" scale="-1 1 1"/></geometry>
    </collision>
  </link>
  <joint name="cup5_jaw_rear" type="revolute">
    <parent link="cup5"/>
    <child link="cup5_jaw_rear"/>
    <origin xyz="-0.03 0 -0.12" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.35" upper="0" effort="20" velocity="10"/>
    <mimic joint="cup5_jaw_front" multiplier="-1" offset="0"/>
  </joint>
</robot>
