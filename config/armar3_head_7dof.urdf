<?xml version="1.0"?>
<!--
  ARMAR-III head, full 7-joint model (Fig. 2b): four neck joints, the
  common eye tilt and two independent eye pans at +-46.5 mm lateral (baseline
  93 mm, Simox model). A chain head_base -> eye_left_camera (or
  eye_right_camera) has six revolute joints; the other eye's pan is outside
  that chain. Frames: head_base is the paper's base frame B
  (x forward, y left, z up), with its origin where the lower pitch, roll and
  yaw axes intersect. All link frames are parallel to B at q = 0, which is
  the upright posture looking straight ahead (the range centres).

  Source of every number:
  - Chain, axes and geometry: the paper's Table I (DH: alpha = -pi/2, pi/2,
    pi/2, pi, pi/2, 0; a4, a6; d3 < 0) with B_T_0 = Rx(-pi/2) and 6_T_E = I,
    with the ARMAR-III dimensions of the Simox model
    (VirtualRobot/data/robots/ArmarIII/ArmarIII-Head.xml, see shared NOTES):
      |d3| = 0.120 m   upper pitch axis above the neck intersection point;
      eye tilt axis 0.0545 m up and 0.100 m forward of the upper pitch axis
      (a4 = hypot(0.100, 0.0545) = 0.11389 m at atan2(0.0545, 0.100) = 28.59 deg);
      a6 = 0.020 m     camera centre in front of the eye pan axis.
    Table I with theta_i = q_i puts the neck along x_B at q = 0; the joint
    offsets theta_i = q_i + (pi/2, pi/2, pi/2, pi + 28.59 deg, 28.59 deg, 0)
    make q = 0 the upright posture. tests/head_model_test.cpp checks that this
    file and that DH table give the same B_T_E to 1e-9.
  - Axis signs follow Table I (z_{i-1} of the DH frames): q1 about +y (pitch,
    positive = down), q2 about -x (roll), q3 about -z (yaw, positive = right),
    q4 about -y (upper pitch, positive = up), q5 about +y (eye tilt, positive
    = down), q6 about +z (eye pan, positive = left).
  - Position limits: Simox model: neck pitch, roll, yaw and upper pitch +-45 deg
    (0.7854 rad); eye tilt -30 ... +45 deg (-0.5236 ... 0.7854 rad); eye pan
    +-30 deg (0.5236 rad).
  - Velocity limits: the Simox model gives 1 rad/s for every joint, which is a
    default, not a measurement. The paper relies on the eyes being faster than
    the neck (saccade-like motion): neck joints keep 1.0 rad/s, the upper
    pitch 1.5 rad/s (a lighter link), eye tilt and pans 4.0 rad/s (small DC
    motors moving only the cameras; human saccades reach 10 rad/s).
  - effort: not used by the gaze controller; 10 N m is a placeholder urdfdom
    requires to be present.
-->
<robot name="armar3_head_7dof">
  <link name="head_base"/>
  <link name="neck_pitch_link"/>
  <link name="neck_roll_link"/>
  <link name="neck_yaw_link"/>
  <link name="head_tilt_link"/>
  <link name="eye_tilt_link"/>
  <link name="eye_left_pan_link"/>
  <link name="eye_left_camera"/>
  <link name="eye_right_pan_link"/>
  <link name="eye_right_camera"/>

  <joint name="neck_1_pitch" type="revolute">
    <parent link="head_base"/>
    <child link="neck_pitch_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.7853981634" upper="0.7853981634" velocity="1.0" effort="10"/>
  </joint>
  <joint name="neck_2_roll" type="revolute">
    <parent link="neck_pitch_link"/>
    <child link="neck_roll_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-0.7853981634" upper="0.7853981634" velocity="1.0" effort="10"/>
  </joint>
  <joint name="neck_3_yaw" type="revolute">
    <parent link="neck_roll_link"/>
    <child link="neck_yaw_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.7853981634" upper="0.7853981634" velocity="1.0" effort="10"/>
  </joint>
  <!-- upper pitch axis: |d3| = 0.120 m above the neck intersection point -->
  <joint name="head_tilt" type="revolute">
    <parent link="neck_yaw_link"/>
    <child link="head_tilt_link"/>
    <origin xyz="0 0 0.120" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.7853981634" upper="0.7853981634" velocity="1.5" effort="10"/>
  </joint>
  <!-- common eye tilt axis: 0.100 m forward, 0.0545 m up of the upper pitch axis -->
  <joint name="eye_tilt" type="revolute">
    <parent link="head_tilt_link"/>
    <child link="eye_tilt_link"/>
    <origin xyz="0.100 0 0.0545" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.5235987756" upper="0.7853981634" velocity="4.0" effort="10"/>
  </joint>
  <!-- left eye pan, vertical, 0.0465 m lateral of the head's mid-plane -->
  <joint name="eye_left_pan" type="revolute">
    <parent link="eye_tilt_link"/>
    <child link="eye_left_pan_link"/>
    <origin xyz="0 0.0465 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.5235987756" upper="0.5235987756" velocity="4.0" effort="10"/>
  </joint>
  <joint name="eye_left_camera_fixed" type="fixed">
    <parent link="eye_left_pan_link"/>
    <child link="eye_left_camera"/>
    <origin xyz="0.020 0 0" rpy="0 0 0"/>
  </joint>
  <!-- right eye pan, vertical, -0.0465 m lateral of the head's mid-plane -->
  <joint name="eye_right_pan" type="revolute">
    <parent link="eye_tilt_link"/>
    <child link="eye_right_pan_link"/>
    <origin xyz="0 -0.0465 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.5235987756" upper="0.5235987756" velocity="4.0" effort="10"/>
  </joint>
  <joint name="eye_right_camera_fixed" type="fixed">
    <parent link="eye_right_pan_link"/>
    <child link="eye_right_camera"/>
    <origin xyz="0.020 0 0" rpy="0 0 0"/>
  </joint>
</robot>
