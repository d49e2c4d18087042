<?xml version="1.0"?>
<!-- A second arm, given only as URDF: seven joints, to run the package on an arm that is not the
     PUMA 560 of the paper. It is made up (not a real device), with the features a CAD export has:
       - joint frames offset and turned (xyz, rpy), one of them by a non-right angle (0.3 rad);
       - axes other than z, one of them skew (joint 6);
       - a prismatic joint (joint 3, a length adjustment of the upper arm), and a continuous one;
       - inertials with their own origin and rpy, and full (non-diagonal) inertia tensors;
       - a fixed hand link after joint 7, a sensor link off the chain;
       - rotor inertia and gear ratio per joint in <exo:actuator> (urn:exo-design:urdf): harmonic
         drives of ratio 50 to 120, whose reflected inertias (0.2 to 1.7 kg m^2) dominate the wrist's.
     Masses and inertias are of an upper-limb exoskeleton's order (1 to 3 kg per segment). -->
<robot name="second_arm" xmlns:exo="urn:exo-design:urdf">
  <exo:gravity xyz="0 0 -9.81"/>
  <link name="base"/>

  <link name="shoulder_yaw_link">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="2.2"/>
      <inertia ixx="0.012" ixy="0.0004" ixz="0" iyy="0.011" iyz="0" izz="0.008"/>
    </inertial>
  </link>
  <joint name="shoulder_yaw" type="revolute">
    <parent link="base"/>
    <child link="shoulder_yaw_link"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5" upper="1.5" effort="60" velocity="2"/>
    <exo:actuator rotor_inertia="0.00012" gear_ratio="100"/>
  </joint>

  <link name="shoulder_pitch_link">
    <inertial>
      <origin xyz="0.02 0.1 0" rpy="1.5707963267948966 0 0"/>
      <mass value="2.8"/>
      <inertia ixx="0.021" ixy="-0.0012" ixz="0.0008" iyy="0.018" iyz="0.0005" izz="0.009"/>
    </inertial>
  </link>
  <joint name="shoulder_pitch" type="revolute">
    <parent link="shoulder_yaw_link"/>
    <child link="shoulder_pitch_link"/>
    <origin xyz="0 0.05 0.2" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="2.5" effort="80" velocity="2"/>
    <exo:actuator rotor_inertia="0.00012" gear_ratio="120"/>
  </joint>

  <link name="upper_arm">
    <inertial>
      <origin xyz="0.12 0 0.01" rpy="0 0 0"/>
      <mass value="1.9"/>
      <inertia ixx="0.004" ixy="0.0003" ixz="-0.0002" iyy="0.016" iyz="0.0001" izz="0.015"/>
    </inertial>
  </link>
  <joint name="upper_arm_length" type="prismatic">
    <parent link="shoulder_pitch_link"/>
    <child link="upper_arm"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.05" upper="0.05" effort="200" velocity="0.05"/>
    <exo:actuator rotor_inertia="0.00002" gear_ratio="50"/>
  </joint>

  <link name="elbow_link">
    <inertial>
      <origin xyz="0.1 0 -0.01" rpy="0 0 1.5707963267948966"/>
      <mass value="1.4"/>
      <inertia ixx="0.009" ixy="0.0006" ixz="0" iyy="0.003" iyz="-0.0002" izz="0.0085"/>
    </inertial>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/>
    <child link="elbow_link"/>
    <origin xyz="0.1 -0.02 0" rpy="0 0 1.5707963267948966"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="2.4" effort="40" velocity="3"/>
    <exo:actuator rotor_inertia="0.00008" gear_ratio="100"/>
  </joint>

  <link name="forearm">
    <inertial>
      <origin xyz="0 0.02 0.11" rpy="0 0 0"/>
      <mass value="1.1"/>
      <inertia ixx="0.0052" ixy="0.0001" ixz="0.0003" iyy="0.005" iyz="0.0002" izz="0.0014"/>
    </inertial>
  </link>
  <joint name="forearm_roll" type="revolute">
    <parent link="elbow_link"/>
    <child link="forearm"/>
    <origin xyz="0.22 0 0" rpy="0 -1.5707963267948966 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.6" upper="1.6" effort="15" velocity="3"/>
    <exo:actuator rotor_inertia="0.00003" gear_ratio="100"/>
  </joint>

  <link name="wrist_link">
    <inertial>
      <origin xyz="0.01 0 0.03" rpy="0.2 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.0009" ixy="0.00005" ixz="0.0001" iyy="0.0011" iyz="0" izz="0.0007"/>
    </inertial>
  </link>
  <joint name="wrist_flexion" type="continuous">
    <parent link="forearm"/>
    <child link="wrist_link"/>
    <origin xyz="0 0 0.25" rpy="0 0 0"/>
    <axis xyz="0.6 0.8 0"/>
    <exo:actuator rotor_inertia="0.00003" gear_ratio="100"/>
  </joint>

  <link name="hand_mount">
    <inertial>
      <origin xyz="0 0 0.04" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.0004" ixy="0" ixz="0.00002" iyy="0.0005" iyz="0" izz="0.0003"/>
    </inertial>
  </link>
  <joint name="wrist_deviation" type="revolute">
    <parent link="wrist_link"/>
    <child link="hand_mount"/>
    <origin xyz="0.02 0 0.05" rpy="0.3 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6" upper="0.6" effort="8" velocity="3"/>
    <exo:actuator rotor_inertia="0.00002" gear_ratio="100"/>
  </joint>

  <link name="hand">
    <inertial>
      <origin xyz="0 0 0.06" rpy="0 0 0"/>
      <mass value="0.45"/>
      <inertia ixx="0.0006" ixy="0.00001" ixz="0" iyy="0.0007" iyz="0.00002" izz="0.0002"/>
    </inertial>
  </link>
  <joint name="hand_fixed" type="fixed">
    <parent link="hand_mount"/>
    <child link="hand"/>
    <origin xyz="0 0 0.08" rpy="0 0 1.5707963267948966"/>
  </joint>

  <link name="imu"/>
  <joint name="imu_mount" type="fixed">
    <parent link="forearm"/>
    <child link="imu"/>
    <origin xyz="0.03 0 0.1" rpy="0 0 0"/>
  </joint>
</robot>
