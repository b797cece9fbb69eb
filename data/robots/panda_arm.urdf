<?xml version="1.0"?>
<!--
  7-DOF arm modelled on the Franka Emika Panda (kinematics from Franka's published DH
  table, joint limits from Franka's datasheet).  Masses and inertias are APPROXIMATED
  (solid cylinders, our own estimates): do not quote torques as the real Panda's.
  Mounted like a human right shoulder: the base link "arm_base" (x forward, y left,
  z up) has its origin at the shoulder centre (where joints 1-3 intersect); the Panda's
  link0 lies inside the torso with joint 1 pointing to the right (-y, shoulder flexion),
  joint 2 then forward (abduction: q2 = pi/2 lets the arm hang), joint 3 along the upper arm.
  Every number is explained in data/robots/README.md.  Joint origins follow from the
  modified DH rows (a, d, alpha): xyz = (a, -d sin(alpha), d cos(alpha)), rpy = (alpha, 0, 0).
-->
<robot name="panda_arm">
  <!-- visual materials (the viewer only; Pinocchio ignores <visual>) -->
  <material name="housing"><color rgba="0.35 0.35 0.40 1"/></material>
  <material name="shell"><color rgba="0.90 0.90 0.92 1"/></material>
  <link name="arm_base"/>
  <link name="panda_link0"/>
  <joint name="mount" type="fixed">
    <parent link="arm_base"/>
    <child link="panda_link0"/>
    <origin xyz="0 0.333 0" rpy="1.5707963268 1.5707963268 0"/>
  </joint>
  <!-- approximated inertial: link 1 -->
  <link name="panda_link1">
    <inertial>
      <origin xyz="0 0 -0.07" rpy="0 0 0"/>
      <mass value="4.97"/>
      <inertia ixx="0.0369437" ixy="0" ixz="0" iyy="0.0369437" iyz="0" izz="0.008946"/>
    </inertial>
    <!-- visual only (a sphere at the joint, one at the centre of mass); not used by pcaimit's kinematics or dynamics -->
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.055"/></geometry>
      <material name="housing"/>
    </visual>
    <visual>
      <origin xyz="0 0 -0.07" rpy="0 0 0"/>
      <geometry><sphere radius="0.045"/></geometry>
      <material name="shell"/>
    </visual>
  </link>
  <joint name="panda_joint1" type="revolute">
    <parent link="panda_link0"/>
    <child link="panda_link1"/>
    <origin xyz="0 0 0.333" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
  </joint>
  <!-- approximated inertial: link 2 -->
  <link name="panda_link2">
    <inertial>
      <origin xyz="0 -0.07 0" rpy="0 0 0"/>
      <mass value="0.65"/>
      <inertia ixx="0.001365" ixy="0" ixz="0" iyy="0.001365" iyz="0" izz="0.00117"/>
    </inertial>
    <!-- visual only (a sphere at the joint, one at the centre of mass); not used by pcaimit's kinematics or dynamics -->
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.055"/></geometry>
      <material name="housing"/>
    </visual>
    <visual>
      <origin xyz="0 -0.07 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.045"/></geometry>
      <material name="shell"/>
    </visual>
  </link>
  <joint name="panda_joint2" type="revolute">
    <parent link="panda_link1"/>
    <child link="panda_link2"/>
    <origin xyz="0 0 0" rpy="-1.5707963268 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.7628" upper="1.7628" effort="87" velocity="2.175"/>
  </joint>
  <!-- approximated inertial: link 3 -->
  <link name="panda_link3">
    <inertial>
      <origin xyz="0.03 0 -0.1" rpy="0 0 0"/>
      <mass value="3.23"/>
      <inertia ixx="0.027132" ixy="0" ixz="0" iyy="0.027132" iyz="0" izz="0.005814"/>
    </inertial>
    <!-- visual only (a sphere at the joint, one at the centre of mass); not used by pcaimit's kinematics or dynamics -->
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.055"/></geometry>
      <material name="housing"/>
    </visual>
    <visual>
      <origin xyz="0.03 0 -0.1" rpy="0 0 0"/>
      <geometry><sphere radius="0.045"/></geometry>
      <material name="shell"/>
    </visual>
  </link>
  <joint name="panda_joint3" type="revolute">
    <parent link="panda_link2"/>
    <child link="panda_link3"/>
    <origin xyz="0 -0.316 0" rpy="1.5707963268 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
  </joint>
  <!-- approximated inertial: link 4 -->
  <link name="panda_link4">
    <inertial>
      <origin xyz="-0.04 0.1 0" rpy="0 0 0"/>
      <mass value="3.59"/>
      <inertia ixx="0.030156" ixy="0" ixz="0" iyy="0.030156" iyz="0" izz="0.006462"/>
    </inertial>
    <!-- visual only (a sphere at the joint, one at the centre of mass); not used by pcaimit's kinematics or dynamics -->
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.055"/></geometry>
      <material name="housing"/>
    </visual>
    <visual>
      <origin xyz="-0.04 0.1 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.045"/></geometry>
      <material name="shell"/>
    </visual>
  </link>
  <joint name="panda_joint4" type="revolute">
    <parent link="panda_link3"/>
    <child link="panda_link4"/>
    <origin xyz="0.0825 0 0" rpy="1.5707963268 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0718" upper="-0.0698" effort="87" velocity="2.175"/>
  </joint>
  <!-- approximated inertial: link 5 -->
  <link name="panda_link5">
    <inertial>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <mass value="1.23"/>
      <inertia ixx="0.00999375" ixy="0" ixz="0" iyy="0.00999375" iyz="0" izz="0.0015375"/>
    </inertial>
    <!-- visual only (a sphere at the joint, one at the centre of mass); not used by pcaimit's kinematics or dynamics -->
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.055"/></geometry>
      <material name="housing"/>
    </visual>
    <visual>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><sphere radius="0.045"/></geometry>
      <material name="shell"/>
    </visual>
  </link>
  <joint name="panda_joint5" type="revolute">
    <parent link="panda_link4"/>
    <child link="panda_link5"/>
    <origin xyz="-0.0825 0.384 0" rpy="-1.5707963268 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
  </joint>
  <!-- approximated inertial: link 6 -->
  <link name="panda_link6">
    <inertial>
      <origin xyz="0.04 0 0" rpy="0 0 0"/>
      <mass value="1.67"/>
      <inertia ixx="0.00243542" ixy="0" ixz="0" iyy="0.00243542" iyz="0" izz="0.0020875"/>
    </inertial>
    <!-- visual only (a sphere at the joint, one at the centre of mass); not used by pcaimit's kinematics or dynamics -->
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.055"/></geometry>
      <material name="housing"/>
    </visual>
    <visual>
      <origin xyz="0.04 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.045"/></geometry>
      <material name="shell"/>
    </visual>
  </link>
  <joint name="panda_joint6" type="revolute">
    <parent link="panda_link5"/>
    <child link="panda_link6"/>
    <origin xyz="0 0 0" rpy="1.5707963268 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.0175" upper="3.7525" effort="12" velocity="2.61"/>
  </joint>
  <!-- approximated inertial: link 7 -->
  <link name="panda_link7">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="0.74"/>
      <inertia ixx="0.000912667" ixy="0" ixz="0" iyy="0.000912667" iyz="0" izz="0.000592"/>
    </inertial>
    <!-- visual only (a sphere at the joint, one at the centre of mass); not used by pcaimit's kinematics or dynamics -->
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.055"/></geometry>
      <material name="housing"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><sphere radius="0.045"/></geometry>
      <material name="shell"/>
    </visual>
  </link>
  <joint name="panda_joint7" type="revolute">
    <parent link="panda_link6"/>
    <child link="panda_link7"/>
    <origin xyz="0.088 0 0" rpy="1.5707963268 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
  </joint>
  <!-- flange: 0.107 m along joint 7 (DH d_F); approximated Franka Hand inertial -->
  <link name="panda_hand">
    <inertial>
      <origin xyz="0 0 0.06" rpy="0 0 0"/>
      <mass value="0.73"/>
      <inertia ixx="0.001168" ixy="0" ixz="0" iyy="0.001168" iyz="0" izz="0.000584"/>
    </inertial>
    <!-- visual only (a box for the hand); not used by pcaimit's kinematics or dynamics -->
    <visual>
      <origin xyz="0 0 0.06" rpy="0 0 0"/>
      <geometry><box size="0.06 0.2 0.06"/></geometry>
      <material name="shell"/>
    </visual>
  </link>
  <joint name="flange" type="fixed">
    <parent link="panda_link7"/>
    <child link="panda_hand"/>
    <origin xyz="0 0 0.107" rpy="0 0 0"/>
  </joint>
  <link name="shoulder"/>
  <joint name="shoulder_frame" type="fixed">
    <parent link="panda_link2"/>
    <child link="shoulder"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="elbow"/>
  <joint name="elbow_frame" type="fixed">
    <parent link="panda_link4"/>
    <child link="elbow"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="wrist"/>
  <joint name="wrist_frame" type="fixed">
    <parent link="panda_link6"/>
    <child link="wrist"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="thumb"/>
  <joint name="thumb_frame" type="fixed">
    <parent link="panda_hand"/>
    <child link="thumb"/>
    <origin xyz="0 0.04 0.07" rpy="0 0 0"/>
  </joint>
  <link name="pinky"/>
  <joint name="pinky_frame" type="fixed">
    <parent link="panda_hand"/>
    <child link="pinky"/>
    <origin xyz="0 -0.04 0.07" rpy="0 0 0"/>
  </joint>
</robot>
