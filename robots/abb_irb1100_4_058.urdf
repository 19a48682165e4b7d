<?xml version="1.0"?>
<!--
  ABB IRB 1100-4/0.58 (the paper's second robot, Sec. IV-D), kinematics only, written for
  tossnet in the layout of ROS-Industrial's ABB support packages: z up, x forward, axis 1 about
  z, axes 2, 3 and 5 about y, axes 4 and 6 about x, all zero with the upper arm vertical and the
  forearm horizontal.

  Lengths (ABB product specification IRB 1100, 3HAC064992-001, dimension drawing of the 4/0.58
  variant; the same values are in the public CAD-derived URDF of work-r-labs/robots):
  axis 2 327 mm above the base, upper arm (axis 2 -> 3) 280 mm, forearm offset 10 mm above
  axis 3, axis 3 -> wrist centre (axis 5) 300 mm, wrist centre -> flange 63.4 mm. Reach 0.58 m.

  Limits: working ranges axis 1 ±230°, axis 2 -115°..+113°, axis 3 -205°..+55°, axis 4 ±230°,
  axis 5 -125°..+120°, axis 6 ±400°; speeds 460, 380, 400, 590, 600, 750 °/s. These are the
  nominal catalogue values as we read them: check them against your controller's motion
  configuration before trusting a plan near a limit.

  tool0 is the flange frame: z out of the flange (link_6's x), x up at zero.
-->
<robot name="abb_irb1100_4_058">
  <link name="base_link"/>
  <link name="link_1"/>
  <link name="link_2"/>
  <link name="link_3"/>
  <link name="link_4"/>
  <link name="link_5"/>
  <link name="link_6"/>
  <link name="tool0"/>
  <joint name="joint_1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.01425727958696" upper="4.01425727958696" effort="0" velocity="8.02851455917392"/>
  </joint>
  <joint name="joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0 0 0.327" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.00712863979348" upper="1.97222205475359" effort="0" velocity="6.63225115757845"/>
  </joint>
  <joint name="joint_3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0 0 0.280" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.57792496658838" upper="0.959931088596881" effort="0" velocity="6.98131700797732"/>
  </joint>
  <joint name="joint_4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0 0 0.010" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-4.01425727958696" upper="4.01425727958696" effort="0" velocity="10.2974425867665"/>
  </joint>
  <joint name="joint_5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0.300 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.18166156499291" upper="2.0943951023932" effort="0" velocity="10.471975511966"/>
  </joint>
  <joint name="joint_6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0.0634 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-6.98131700797732" upper="6.98131700797732" effort="0" velocity="13.0899693899575"/>
  </joint>
  <joint name="joint_6-tool0" type="fixed">
    <parent link="link_6"/>
    <child link="tool0"/>
    <origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/>
  </joint>
</robot>
