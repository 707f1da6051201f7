<?xml version="1.0"?>
<!--
  ROBOTIS OP2 torso and arms (3 DOF per arm) for readerlab's SequentialTouch task.
  Written for this project from the numbers in shared/reference/op2/ (op2_arm_kinematics.json);
  assets/op2/README.md gives the source of every number, the frame conventions and how a
  loader must read the collision shapes and the hand-tip frames.
  Check it with: python3 tools/check_op2_urdf.py

  Units: m, rad, kg, kg*m^2, N*m, rad/s.  Frames: x forward, y left, z up.
  body_link is the root; the loader fixes it to the world.
  Collisions named *_capsule are capsules written as cylinders: same radius, same axis (the
  collision frame's z), and the cylinder's length is the capsule's full tip-to-tip length.
  *_hand_tip links are massless frames (no inertial, no geometry), not bodies.
-->
<robot name="op2_arms">

  <!-- ===================== torso (fixed) ===================== -->
  <link name="body_link">
    <inertial>
      <origin xyz="-0.0235 0 -0.03525" rpy="0 0 0"/>
      <mass value="0.97559947"/>
      <inertia ixx="0.001879411079" ixy="0" ixz="0" iyy="0.00175933104423" iyz="0" izz="0.00181176951575"/>
    </inertial>
    <collision name="torso_box">
      <origin xyz="-0.0235 0 -0.03525" rpy="0 0 0"/>
      <geometry><box size="0.102 0.109 0.106"/></geometry>
    </collision>
  </link>

  <!-- ===================== left arm ===================== -->
  <joint name="l_sho_pitch" type="revolute">
    <parent link="body_link"/>
    <child link="l_sho_pitch_link"/>
    <origin xyz="0 0.0575 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14" upper="2.85" effort="2.5" velocity="5.7596"/>
    <dynamics damping="0.002" friction="0.025"/>
  </joint>

  <link name="l_sho_pitch_link">
    <inertial>
      <origin xyz="0.001394 0.010977 0.012641" rpy="0 0 0"/>
      <mass value="0.025913"/>
      <inertia ixx="5.476798e-06" ixy="-4.517433e-07" ixz="3.340695e-07" iyy="9.775817e-06" iyz="1.691184e-06" izz="1.05111e-05"/>
    </inertial>
    <collision name="l_shoulder_box">
      <origin xyz="0 0.015 -0.007" rpy="0 0 0"/>
      <geometry><box size="0.04 0.03 0.035"/></geometry>
    </collision>
  </link>

  <joint name="l_sho_roll" type="revolute">
    <parent link="l_sho_pitch_link"/>
    <child link="l_sho_roll_link"/>
    <origin xyz="0 0.0245 -0.016" rpy="0.7853981633974483 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-2.25" upper="0.77" effort="2.5" velocity="5.7596"/>
    <dynamics damping="0.002" friction="0.025"/>
  </joint>

  <link name="l_sho_roll_link">
    <inertial>
      <origin xyz="0.000734 0.00066 -0.036239" rpy="0 0 0"/>
      <mass value="0.168377"/>
      <inertia ixx="0.0001134083" ixy="-8.814345e-07" ixz="1.825145e-06" iyy="0.0001220284" iyz="-2.081263e-06" izz="3.808844e-05"/>
    </inertial>
    <!-- capsule r 0.02, segment (0.003 0 -0.01)..(0.003 0 -0.062) -->
    <collision name="l_upper_arm_capsule">
      <origin xyz="0.003 0 -0.036" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.092"/></geometry>
    </collision>
  </link>

  <joint name="l_el" type="revolute">
    <parent link="l_sho_roll_link"/>
    <child link="l_el_link"/>
    <origin xyz="0.016 0 -0.06" rpy="0 -1.5707963267948966 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.18" upper="1.63" effort="2.5" velocity="5.7596"/>
    <dynamics damping="0.002" friction="0.025"/>
  </joint>

  <link name="l_el_link">
    <inertial>
      <origin xyz="-0.01349 0.006666 -0.045838" rpy="0 0 0"/>
      <mass value="0.0592885"/>
      <inertia ixx="8.684545e-05" ixy="4.363605e-07" ixz="-6.485593e-06" iyy="8.685527e-05" iyz="5.302031e-06" izz="2.119208e-05"/>
    </inertial>
    <!-- capsule r 0.016, segment (-0.016 0.008 -0.02)..(-0.016 0.008 -0.113); its far pole is the hand tip -->
    <collision name="l_lower_arm_capsule">
      <origin xyz="-0.016 0.008 -0.0665" rpy="0 0 0"/>
      <geometry><cylinder radius="0.016" length="0.125"/></geometry>
    </collision>
  </link>

  <joint name="l_hand_tip_joint" type="fixed">
    <parent link="l_el_link"/>
    <child link="l_hand_tip"/>
    <origin xyz="-0.016 0.008 -0.129" rpy="0 0 0"/>
  </joint>

  <link name="l_hand_tip"/>

  <!-- ===================== right arm ===================== -->
  <joint name="r_sho_pitch" type="revolute">
    <parent link="body_link"/>
    <child link="r_sho_pitch_link"/>
    <origin xyz="0 -0.0575 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.14" upper="3.14" effort="2.5" velocity="5.7596"/>
    <dynamics damping="0.002" friction="0.025"/>
  </joint>

  <link name="r_sho_pitch_link">
    <inertial>
      <origin xyz="0.001394 -0.010977 0.010241" rpy="0 0 0"/>
      <mass value="0.025913"/>
      <inertia ixx="5.476798e-06" ixy="4.517433e-07" ixz="3.340695e-07" iyy="9.775817e-06" iyz="-1.691184e-06" izz="1.05111e-05"/>
    </inertial>
    <collision name="r_shoulder_box">
      <origin xyz="0 -0.015 -0.007" rpy="0 0 0"/>
      <geometry><box size="0.04 0.03 0.035"/></geometry>
    </collision>
  </link>

  <joint name="r_sho_roll" type="revolute">
    <parent link="r_sho_pitch_link"/>
    <child link="r_sho_roll_link"/>
    <origin xyz="0 -0.0245 -0.016" rpy="-0.7853981633974483 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-0.68" upper="2.3" effort="2.5" velocity="5.7596"/>
    <dynamics damping="0.002" friction="0.025"/>
  </joint>

  <link name="r_sho_roll_link">
    <inertial>
      <origin xyz="0.000734 -0.00066 -0.036239" rpy="0 0 0"/>
      <mass value="0.168377"/>
      <inertia ixx="0.0001134083" ixy="8.814345e-07" ixz="1.825145e-06" iyy="0.0001220284" iyz="2.081263e-06" izz="3.808844e-05"/>
    </inertial>
    <!-- capsule r 0.02, segment (0.003 0 -0.01)..(0.003 0 -0.062) -->
    <collision name="r_upper_arm_capsule">
      <origin xyz="0.003 0 -0.036" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.092"/></geometry>
    </collision>
  </link>

  <joint name="r_el" type="revolute">
    <parent link="r_sho_roll_link"/>
    <child link="r_el_link"/>
    <origin xyz="0.016 0 -0.06" rpy="0 -1.5707963267948966 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.65" upper="1.16" effort="2.5" velocity="5.7596"/>
    <dynamics damping="0.002" friction="0.025"/>
  </joint>

  <link name="r_el_link">
    <inertial>
      <origin xyz="-0.01349 -0.006666 -0.045838" rpy="0 0 0"/>
      <mass value="0.0592885"/>
      <inertia ixx="8.684545e-05" ixy="-4.363605e-07" ixz="-6.485593e-06" iyy="8.685527e-05" iyz="-5.302031e-06" izz="2.119208e-05"/>
    </inertial>
    <!-- capsule r 0.016, segment (-0.016 -0.008 -0.02)..(-0.016 -0.008 -0.113); its far pole is the hand tip -->
    <collision name="r_lower_arm_capsule">
      <origin xyz="-0.016 -0.008 -0.0665" rpy="0 0 0"/>
      <geometry><cylinder radius="0.016" length="0.125"/></geometry>
    </collision>
  </link>

  <joint name="r_hand_tip_joint" type="fixed">
    <parent link="r_el_link"/>
    <child link="r_hand_tip"/>
    <origin xyz="-0.016 -0.008 -0.129" rpy="0 0 0"/>
  </joint>

  <link name="r_hand_tip"/>

</robot>
